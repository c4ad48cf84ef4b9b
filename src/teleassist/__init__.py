"""teleassist: interface-aware assistance for assistive-robot teleoperation.

The functional core (model, task, simulation, metrics) is plain Python/numpy;
the services in :mod:`teleassist.services` are thin shells that move its inputs
and outputs over Zenoh as the msgspec messages of :mod:`teleassist.schemas`.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("teleassist")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
