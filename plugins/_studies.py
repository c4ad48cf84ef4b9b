"""What a study contributes: replay sources, trial sets, model formats and lake importers, found by entry point.

A study (the 2020 study built in, or a lab's own package) registers each
capability under its own entry-point group, exactly as an interface plugin
does, so the host never imports a study by name:

- ``teleassist.replay_sources``: a :class:`ReplaySource` opens a recorded raw
  stream (a :class:`~teleassist.plugins.RawSource`) from its own validated
  configuration; the adapter's ``source = "replay"`` and ``teleassist plugins
  play`` replay it through a discretiser;
- ``teleassist.trial_sets``: a :class:`TrialSet` is a fixed list of trial
  configurations, each recorded under its own assistance condition; the
  simulator's ``schedule.trials`` and the study app's ``trials`` name one;
- ``teleassist.model_formats``: a :class:`ModelFormat` reads another
  project's model files and calibration recordings (``teleassist model
  import|fit|check|show``);
- ``teleassist.importers``: an :class:`Importer` turns a study's logs into
  lake sessions (``teleassist import NAME SRC``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import msgspec

from teleassist.errors import ConfigError

if TYPE_CHECKING:  # annotations only: the model and task cores do not import plugins
    from teleassist.model.fitting import DistortionTrial, MappingTrial
    from teleassist.model.user_model import UserModel
    from teleassist.model.vocabulary import ControlMapping
    from teleassist.plugins._player import RawSource
    from teleassist.task import Trial


@runtime_checkable
class ReplaySource(Protocol):
    """A kind of recorded raw stream, opened from its own configuration (``config_type``'s fields, all with defaults)."""

    name: str
    config_type: type[msgspec.Struct]

    def open(self, *, config: Any, instance: str, lake: Path) -> RawSource:
        """The recording ``config`` names, as raw samples of interface instance ``instance`` in recorded order.

        ``lake`` is the deployment's lake (a source of logged sessions reads it). Raises
        :class:`~teleassist.errors.ConfigError` naming what is missing.
        """
        ...


@dataclass(frozen=True)
class StudyTrial:
    """One trial configuration of a trial set: the condition it was recorded under and its index in the set."""

    condition: str
    trial: Trial
    index: int


@runtime_checkable
class TrialSet(Protocol):
    """A study's fixed trial configurations, in index order."""

    name: str

    def trials(self) -> Sequence[StudyTrial]: ...


def split_into_blocks(trial_set: TrialSet, order: Sequence[str], per_block: int) -> list[list[StudyTrial]]:
    """The trials of each block of ``order``: a condition's configurations dealt to its blocks in index order.

    Every configuration runs at most once; a condition with too few configurations
    left for a block is a :class:`~teleassist.errors.ConfigError` that says how many there are.
    """
    by_condition: dict[str, list[StudyTrial]] = {}
    for t in trial_set.trials():
        by_condition.setdefault(t.condition, []).append(t)
    used: dict[str, int] = {}
    blocks = []
    for condition in order:
        pool, start = by_condition.get(condition, []), used.get(condition, 0)
        chosen = pool[start : start + per_block]
        if len(chosen) < per_block:
            have = ", ".join(f"{k}: {len(v)}" for k, v in sorted(by_condition.items())) or "none"
            raise ConfigError(
                f"trial set {trial_set.name!r} has {len(pool)} configurations for condition {condition!r}; "
                f"the blocks need {start + per_block} (it has {have})"
            )
        used[condition] = start + per_block
        blocks.append(chosen)
    return blocks


@dataclass(frozen=True)
class CalibrationData:
    """Both calibration phases of one participant as a model format read them, with the provenance of the files."""

    mapping: ControlMapping
    internal: list[MappingTrial]
    """Phase 1: p(φi|a) prompts and answers."""
    distortion: list[DistortionTrial]
    """Phase 2: p(φm|φi) prompts and the measured labels in their windows."""
    source: dict[str, str] = field(default_factory=dict)
    """What was read: the folder and a digest per file (goes into the fitted model's metadata)."""


@runtime_checkable
class ModelFormat(Protocol):
    """Another project's model files (and, optionally, its calibration recordings)."""

    name: str

    def recognises(self, document: Any) -> bool:
        """True when a decoded JSON document is a model file of this format (how ``model show FILE`` picks a reader)."""
        ...

    def read_model(self, path: Path, *, participant: str | None = None) -> UserModel:
        """One model file as a teleassist model (``participant`` overrides the id the file gives)."""
        ...

    def read_calibration(self, folder: Path) -> CalibrationData:
        """One participant's calibration recordings; a format without recordings raises ConfigError."""
        ...

    # Optional: ``read_raw_calibration(folder, participants) -> list[Recording]``, the raw phase-2 streams of a
    # folder of participants with their prompts (:class:`teleassist.model.intent.Recording`), for intent models.


@runtime_checkable
class Importer(Protocol):
    """A study's logs into lake sessions."""

    name: str

    def run(
        self,
        src: Path,
        lake: Path,
        *,
        participants: Sequence[str] | None,
        replace_existing: bool,
        skip_existing: bool,
        processes: int | None,
    ) -> Iterator[str]:
        """Import and yield one report line per session (or missing input) as it goes."""
        ...


def validated_config(config_type: type[msgspec.Struct], data: Any, who: str) -> Any:
    """A plugin's configuration from None (its defaults), a Struct, a mapping (TOML) or JSON; ConfigError names ``who``."""
    try:
        if data is None:
            return config_type()
        if isinstance(data, (bytes, str)):
            return msgspec.json.decode(data, type=config_type)
        if isinstance(data, msgspec.Struct):
            data = msgspec.to_builtins(data)
        return msgspec.convert(data, config_type)
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise ConfigError(f"{who} configuration: {exc}") from None


def read_model_file(path: str | Path, *, participant: str | None = None) -> UserModel:
    """A teleassist model file, or one of an installed model format (told apart by the format's ``recognises``)."""
    from teleassist.model.errors import ModelError
    from teleassist.model.user_model import FORMAT, load_model
    from teleassist.plugins._registry import available, interface_mappings, load_model_format

    path = Path(path)
    try:
        document = msgspec.json.decode(path.read_bytes())
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model file ({exc.strerror})") from None
    except msgspec.DecodeError as exc:
        raise ModelError(f"{path}: not JSON ({exc})") from None
    if isinstance(document, dict) and document.get("format") == FORMAT:
        return load_model(path, mappings=interface_mappings())  # a model of any installed interface
    formats = [load_model_format(name) for name in available("model_format")]
    for fmt in formats:
        if fmt.recognises(document):
            return fmt.read_model(path, participant=participant)
    known = ", ".join(["teleassist", *(f.name for f in formats)])
    raise ModelError(f"{path}: not a model file of a known format ({known})")
