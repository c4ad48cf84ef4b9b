"""The service runtime: configuration, the service base class and runner, logging, the supervisor."""
