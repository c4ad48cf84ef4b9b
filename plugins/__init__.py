"""The public door for plugin authors: everything an interface or assistance plugin needs.

Import from here, never from the underscored modules behind it (they move;
these names do not). An interface plugin is an object registered under the
entry-point group ``teleassist.interfaces`` (see ``plugins/README.md``)::

    [project.entry-points."teleassist.interfaces"]
    chin_switch = "teleassist_chin_switch:INTERFACE"

Every plugin kind is one entry-point group in :data:`PLUGIN_GROUPS`
(interfaces here, assistance policies under ``teleassist.assistance``);
:func:`installed` lists them all, :func:`available` gives the names that may
load under the ``TELEASSIST_PLUGINS`` allow-list, and :func:`load_interface`
loads and validates one interface by name. ``teleassist.plugins.testing`` is
the contract kit a plugin package runs against itself.
"""

from teleassist.errors import ConfigError, PluginError
from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping, InterfaceSpec, TaskSpec
from teleassist.plugins._calibration import CalibrationRecipe, Phase1Item, standard_recipe
from teleassist.plugins._contract import (
    CONTRACT_VERSION,
    Discretiser,
    Example,
    Interface,
    InterfacePlugin,
    InterfaceTraits,
    command_of,
    finite,
    measured,
    sample_time,
    unknown_task,
)
from teleassist.plugins._devices import (
    DeviceBackend,
    DeviceError,
    DeviceInfo,
    DeviceState,
    DeviceStream,
    Reconnecting,
    all_backends,
    find_device,
)
from teleassist.plugins._devices.linux import EvdevBackend, EvdevDecoder, JsDecoder, LinuxJoystickBackend
from teleassist.plugins._devices.sdl import SdlBackend
from teleassist.plugins._keyboard import HeldKeys, KeyboardEmulation, KeyEvent
from teleassist.plugins._paradigms import (
    PARADIGMS,
    STOP,
    Drive,
    Momentary,
    MotionParadigm,
    Proportional,
    SelfStopLatch,
    TimedLatch,
    paradigm,
)
from teleassist.plugins._player import Argallab2020Calibration, Played, RawSource, argallab2020_samples, fire_due, play, step_after_due
from teleassist.plugins._registry import (
    ALLOW_ENV,
    ASSISTANCE_GROUP,
    INTERFACE_GROUP,
    PLUGIN_GROUPS,
    LoadedInterface,
    PluginInfo,
    available,
    installed,
    load_interface,
    load_plugin,
    load_plugin_object,
    validate_interface,
)
from teleassist.schemas import GenericSample, HeadArraySample, JoystickSample, MeasuredAction, RawSample, RobotCommand, SipPuffSample

__all__ = [
    "ALLOW_ENV",
    "ASSISTANCE_GROUP",
    "CONTRACT_VERSION",
    "INTERFACE_GROUP",
    "PARADIGMS",
    "PLUGIN_GROUPS",
    "POINT_ROBOT",
    "STOP",
    "Argallab2020Calibration",
    "CalibrationRecipe",
    "ConfigError",
    "ControlMapping",
    "DeviceBackend",
    "DeviceError",
    "DeviceInfo",
    "DeviceState",
    "DeviceStream",
    "Discretiser",
    "Drive",
    "EvdevBackend",
    "EvdevDecoder",
    "Example",
    "GenericSample",
    "HeadArraySample",
    "HeldKeys",
    "Interface",
    "InterfacePlugin",
    "InterfaceSpec",
    "InterfaceTraits",
    "JoystickSample",
    "JsDecoder",
    "KeyEvent",
    "KeyboardEmulation",
    "LinuxJoystickBackend",
    "LoadedInterface",
    "MeasuredAction",
    "Momentary",
    "MotionParadigm",
    "Phase1Item",
    "Played",
    "PluginError",
    "PluginInfo",
    "Proportional",
    "RawSample",
    "RawSource",
    "Reconnecting",
    "RobotCommand",
    "SdlBackend",
    "SelfStopLatch",
    "SipPuffSample",
    "TaskSpec",
    "TimedLatch",
    "all_backends",
    "argallab2020_samples",
    "available",
    "command_of",
    "find_device",
    "finite",
    "fire_due",
    "installed",
    "load_interface",
    "load_plugin",
    "load_plugin_object",
    "measured",
    "paradigm",
    "play",
    "sample_time",
    "standard_recipe",
    "step_after_due",
    "unknown_task",
    "validate_interface",
]
