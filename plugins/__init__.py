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
    GenerativeModel,
    Interface,
    InterfacePlugin,
    InterfaceTraits,
    accepting,
    attempt_action,
    call_accepting,
    command_of,
    finite,
    mapping_switches,
    measured,
    sample_time,
    unknown_task,
)
from teleassist.plugins._keyboard import HeldKeys, KeyboardEmulation, KeyEvent
from teleassist.plugins._paradigms import (
    DEFAULT_LATCH_S,
    DEFAULT_MAX_SILENCE_S,
    PARADIGMS,
    STOP,
    Drive,
    LatchSeconds,
    Momentary,
    MotionParadigm,
    MotionSettings,
    Paradigm,
    Proportional,
    SelfStopLatch,
    Silence,
    TimedLatch,
    paradigm,
)
from teleassist.plugins._player import Played, RawSource, fire_due, play, step_after_due
from teleassist.plugins._registry import (
    ALLOW_ENV,
    ASSISTANCE_GROUP,
    CONTRACT_METHODS,
    INTERFACE_GROUP,
    PLUGIN_GROUPS,
    LoadedInterface,
    PluginInfo,
    available,
    installed,
    load_importer,
    load_interface,
    load_model_format,
    load_plugin,
    load_plugin_object,
    load_replay_source,
    load_trial_set,
    validate_interface,
)
from teleassist.plugins._scaffold import scaffold
from teleassist.plugins._studies import (
    CalibrationData,
    Importer,
    ModelFormat,
    ReplaySource,
    StudyTrial,
    TrialSet,
    read_model_file,
    split_into_blocks,
    validated_config,
)
from teleassist.plugins.devices import (
    DeviceBackend,
    DeviceError,
    DeviceInfo,
    DeviceState,
    DeviceStream,
    Reconnecting,
    all_backends,
    find_device,
)
from teleassist.plugins.devices.linux import EvdevBackend, EvdevDecoder, JsDecoder, LinuxJoystickBackend
from teleassist.plugins.devices.sdl import SdlBackend
from teleassist.schemas import GenericSample, HeadArraySample, JoystickSample, MeasuredAction, RawSample, RobotCommand, SipPuffSample

__all__ = [
    "ALLOW_ENV",
    "ASSISTANCE_GROUP",
    "CONTRACT_METHODS",
    "CONTRACT_VERSION",
    "DEFAULT_LATCH_S",
    "DEFAULT_MAX_SILENCE_S",
    "INTERFACE_GROUP",
    "PARADIGMS",
    "PLUGIN_GROUPS",
    "POINT_ROBOT",
    "STOP",
    "CalibrationData",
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
    "GenerativeModel",
    "GenericSample",
    "HeadArraySample",
    "HeldKeys",
    "Importer",
    "Interface",
    "InterfacePlugin",
    "InterfaceSpec",
    "InterfaceTraits",
    "JoystickSample",
    "JsDecoder",
    "KeyEvent",
    "KeyboardEmulation",
    "LatchSeconds",
    "LinuxJoystickBackend",
    "LoadedInterface",
    "MeasuredAction",
    "ModelFormat",
    "Momentary",
    "MotionParadigm",
    "MotionSettings",
    "Paradigm",
    "Phase1Item",
    "Played",
    "PluginError",
    "PluginInfo",
    "Proportional",
    "RawSample",
    "RawSource",
    "Reconnecting",
    "ReplaySource",
    "RobotCommand",
    "SdlBackend",
    "SelfStopLatch",
    "Silence",
    "SipPuffSample",
    "StudyTrial",
    "TaskSpec",
    "TimedLatch",
    "TrialSet",
    "accepting",
    "all_backends",
    "attempt_action",
    "available",
    "call_accepting",
    "command_of",
    "find_device",
    "finite",
    "fire_due",
    "installed",
    "load_importer",
    "load_interface",
    "load_model_format",
    "load_plugin",
    "load_plugin_object",
    "load_replay_source",
    "load_trial_set",
    "mapping_switches",
    "measured",
    "paradigm",
    "play",
    "read_model_file",
    "sample_time",
    "scaffold",
    "split_into_blocks",
    "standard_recipe",
    "step_after_due",
    "unknown_task",
    "validate_interface",
    "validated_config",
]
