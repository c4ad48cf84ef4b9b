"""The ROS 2 message definitions, type hashes and CDR codec of one distribution, from rosbags.

rosbags is the ``ros2`` extra and is imported on first use, so the rest of
teleassist runs without it; a missing install is one clear error.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Literal, get_args

from teleassist.errors import TeleassistError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

Distro = Literal["humble", "iron", "jazzy", "kilted"]
DISTROS: tuple[Distro, ...] = get_args(Distro)
DEFAULT_DISTRO: Distro = "jazzy"
"""rmw_zenoh's first distribution (Tier 1 since Kilted)."""
TYPE_HASH_NOT_SUPPORTED = "TypeHashNotSupported"
"""The type-hash segment Humble writes: it predates REP 2011's type descriptions."""
_HASHLESS: frozenset[Distro] = frozenset({"humble"})


class Ros2Unavailable(TeleassistError):
    """ROS 2 support was asked for but rosbags is not installed."""


@functools.cache
def typestore(distro: Distro = DEFAULT_DISTRO) -> Typestore:
    """rosbags' type store of ``distro`` (built once per process)."""
    if distro not in DISTROS:
        raise ValueError(f"unknown ROS 2 distribution {distro!r}; expected one of {', '.join(DISTROS)}")
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise Ros2Unavailable("ROS 2 support needs rosbags: pip install 'teleassist[ros2]'") from None
    return get_typestore(Stores[f"ROS2_{distro.upper()}"])


def message_type(typename: str, distro: Distro = DEFAULT_DISTRO) -> type:
    """The rosbags dataclass of ``typename`` (e.g. ``geometry_msgs/msg/Twist``); KeyError names an unknown type."""
    types = typestore(distro).types
    if typename not in types:
        raise KeyError(f"ROS 2 {distro} has no message type {typename!r}")
    return types[typename]


def type_hash(typename: str, distro: Distro = DEFAULT_DISTRO) -> str:
    """The type-hash segment of rmw_zenoh keys: ``RIHS01_<64 hex>`` (REP 2011), or ``TypeHashNotSupported`` on Humble."""
    message_type(typename, distro)
    if distro in _HASHLESS:
        return TYPE_HASH_NOT_SUPPORTED
    return typestore(distro).hash_rihs01(typename)


def message_definition(typename: str, distro: Distro = DEFAULT_DISTRO) -> str:
    """The ``ros2msg`` text of ``typename`` with its dependencies appended, as ros2 bag stores it in an MCAP schema."""
    message_type(typename, distro)
    return typestore(distro).generate_msgdef(typename, ros_version=2)[0]
