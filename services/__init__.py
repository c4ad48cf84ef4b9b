"""teleassist's services: thin shells that subscribe, decode, call the core and publish.

Each service is registered under the entry-point group ``teleassist.services``
and started with ``teleassist run SERVICE``.
"""
