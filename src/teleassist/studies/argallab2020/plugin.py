"""The 2020 study as plugins: its raw recordings, trial configurations, model files and logs, through the host's doors.

Registered in teleassist's own pyproject under the same entry-point groups an
outside study would use (``teleassist.replay_sources``, ``teleassist.trial_sets``,
``teleassist.model_formats``, ``teleassist.importers``), so no host code names
this package.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import msgspec

from teleassist.errors import ConfigError
from teleassist.model.intent.blows import Recording
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.plugins import CalibrationData, StudyTrial
from teleassist.schemas import SipPuffSample
from teleassist.studies.argallab2020 import FIXTURES_ENV, fixture_pack

NAME = "argallab-2020"


def pack_folder(configured: str = "") -> Path:
    """The fixture pack: the configured folder, else ``$TELEASSIST_ARGALLAB_2020`` or the default beside the checkout."""
    pack = Path(configured) if configured else fixture_pack()
    if pack is None or not (pack / "README.md").is_file():
        where = configured or f"${FIXTURES_ENV} or ../shared/fixtures/argallab-2020"
        raise ConfigError(f"{NAME}: the fixture pack is not present at {where}")
    return pack


@dataclass(frozen=True)
class Argallab2020Calibration:
    """The raw ``/joy`` stream of one subject's phase-2 calibration in the 2020 study, as sip-and-puff samples."""

    pack: Path
    subject: str
    instance: str = "sip_and_puff"

    @property
    def name(self) -> str:
        return f"{NAME}:{self.subject}"

    def samples(self) -> Iterator[SipPuffSample]:
        from teleassist.studies.argallab2020.raw import recording

        for _, sample in timed_samples(recording(self.pack, self.subject), instance=self.instance):
            yield sample


def timed_samples(folder: Path, *, instance: str = "sip_and_puff") -> Iterator[tuple[float, SipPuffSample]]:
    """The raw ``/joy`` stream of a phase-2 folder as sip-and-puff samples, each with its receive time.

    The receive time (s on the bag's clock) is the clock of the recording's prompts,
    so a blow can be matched to the prompt window it was made in.
    """
    from teleassist.studies.argallab2020.raw import read_joy

    for row in read_joy(folder):
        yield (
            row.t_s,
            SipPuffSample(
                interface=instance,
                device="breeze",
                pressure=row.pressure + 0.0,
                buttons=list(row.buttons[:2]),
                origin_ns=row.stamp_ns,
                t_ns=row.stamp_ns,
            ),
        )


class RecordingConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Which of the study's raw phase-2 calibration recordings to replay."""

    subject: str = "002"
    """The recorded subject (the pack has 002 and 003)."""
    pack: str = ""
    """The fixture pack folder; "" = $TELEASSIST_ARGALLAB_2020, else ../shared/fixtures/argallab-2020 beside the checkout."""


class Recordings:
    """Replay source ``argallab-2020``: one subject's raw ``/joy`` stream."""

    name = NAME
    config_type = RecordingConfig

    def open(self, *, config: RecordingConfig, instance: str, lake: Path) -> Argallab2020Calibration:
        from teleassist.studies.argallab2020.raw import subjects

        pack = pack_folder(config.pack)
        found = subjects(pack)
        if config.subject not in found:
            raise ConfigError(
                f"{NAME}: no raw calibration recording for subject {config.subject!r}; the pack has {', '.join(found) or 'none'}"
            )
        return Argallab2020Calibration(pack, config.subject, instance)


class TrialConfigurations:
    """Trial set ``argallab-2020``: the study's 36 configurations, each under the condition it was run with."""

    name = NAME

    def trials(self) -> Sequence[StudyTrial]:
        return _trials()


@cache
def _trials() -> tuple[StudyTrial, ...]:
    from teleassist.studies.argallab2020.trial_configs import trial_configs

    return tuple(StudyTrial(c.condition, c.trial, int(c.index)) for c in trial_configs(pack_folder()))


class ModelFiles:
    """Model format ``argallab-2020``: the study's fitted models and its raw calibration recordings."""

    name = NAME

    def recognises(self, document: Any) -> bool:
        from teleassist.studies.argallab2020.models import StudyModel

        try:
            msgspec.convert(document, StudyModel)
        except msgspec.ValidationError:
            return False
        return True

    def read_model(self, path: Path, *, participant: str | None = None) -> UserModel:
        from teleassist.studies.argallab2020.models import read_study_model

        return read_study_model(path, participant=participant)

    def read_calibration(self, folder: Path) -> CalibrationData:
        from teleassist.studies.argallab2020.calibration import read_calibration

        recording = read_calibration(folder)
        source = {"recording": str(folder), **{f"sha256:{k}": v for k, v in recording.files.items()}}
        return CalibrationData(SNP_POINT_ROBOT, recording.internal, recording.distortion, source)

    def read_raw_calibration(self, folder: Path, participants: Sequence[str] | None = None) -> list[Recording]:
        from teleassist.studies.argallab2020.phase2 import read_raw_calibration

        return read_raw_calibration(folder, participants)


class TrialLogs:
    """Importer ``argallab-2020``: each subject's trial logs, model and calibration become the lake session ``argallab2020-<sid>``.

    SRC is laid out like the 2020 study's fixture pack: SRC/trials/<subject>/<subject>_<condition>_assistance_<block>_<trial>.csv[.gz]
    and, where present, SRC/models/<subject>.json, SRC/calibration/<subject>/ and SRC/trial_configs/<idx>.json. Each
    subject's session has measured actions (blow ids), raw pressures, inference results, decisions, commands, robot
    states, trial events (participant, condition, block, trial, configuration), calibration prompts and responses, the
    model announcement and session events. Missing parts are reported and skipped. The wall clock is synthesised from
    2020-03-01T00:00:00Z, so an import is deterministic.
    """

    name = NAME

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
        from teleassist.studies.argallab2020.importer import import_argallab2020

        report = import_argallab2020(
            src, lake, participants=participants, replace_existing=replace_existing, skip_existing=skip_existing, processes=processes
        )
        for missing in report.missing:
            yield f"missing: {missing}"
        for s in report.subjects:
            if s.status == "skipped":
                yield f"{s.session}: already in the lake, skipped"
                continue
            rows = ", ".join(f"{stream} {n}" for stream, n in sorted(s.rows.items()))
            yield f"{s.session}: {s.status}, {s.trials} trials; {rows}"
            if s.decisions_matched is not None:
                yield f"  decisions recomputed from the model: matched {s.decisions_matched} of {s.decisions}"
            if s.unpaired_samples or s.unpaired_commands:
                yield f"  linking: {s.unpaired_samples} measured labels without a recorded output, {s.unpaired_commands} outputs without a measured label"
            for note in s.notes:
                yield f"  note: {note}"
        yield f"lake {report.lake}: {len(report.imported)} session(s) written"


REPLAY = Recordings()
TRIALS = TrialConfigurations()
MODELS = ModelFiles()
IMPORTER = TrialLogs()
