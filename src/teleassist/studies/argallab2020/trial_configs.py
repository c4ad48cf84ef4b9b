"""The 2020 study's trial configurations (``trial_configs/<idx>.json``, fixture README §6) as :class:`~teleassist.task.Trial`.

Each file holds the simulator's ``env_params`` dict. The reader checks every
field it relies on and that the file agrees with itself (the goal lies where
``r_to_g_relative_orientation`` says, the path starts along
``start_direction``), so a damaged or foreign file fails with one sentence that
names it instead of producing a different path.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from teleassist.errors import ConfigError
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.task.trial import DEFAULT_TIME_LIMIT_S, Trial, TrialError

Condition = Literal["filter", "corrective", "none"]

ASSISTANCE_TYPES: dict[int, Condition] = {0: "filter", 1: "corrective", 2: "none"}
"""The source's ``AssistanceType`` enum (checked against the trial CSV names in the fixture README)."""

_RG_ORIENT = {"TOP_RIGHT": (1, 1), "TOP_LEFT": (-1, 1), "BOTTOM_LEFT": (-1, -1), "BOTTOM_RIGHT": (1, -1)}
_START_DIRECTION = {"X": "x", "Y": "y"}
STUDY_TRIALS = range(36)
TRAINING_TRIAL = "training_trial"


@dataclass(frozen=True)
class StudyTrialConfig:
    """One trial configuration of the study: its index, the assistance condition it was run under, and the task."""

    index: int | str
    """0 … 35, or ``"training_trial"``."""
    condition: Condition
    trial: Trial
    path: Path


def _enum(params: dict[str, Any], key: str, cls: str, where: str) -> str:
    value = params.get(key)
    if not (isinstance(value, dict) and value.get("enum") == cls and isinstance(value.get("name"), str)):
        raise ConfigError(f"{where}: env_params.{key} is not a {cls} enum member")
    return value["name"]


def _number(params: dict[str, Any], key: str, where: str) -> float:
    value = params.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where}: env_params.{key} must be a finite number")
    return float(value)


def _position(params: dict[str, Any], key: str, where: str) -> tuple[float, float]:
    value = params.get(key)
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise ConfigError(f"{where}: env_params.{key} must be an [x, y] pair")
    return float(value[0]), float(value[1])


def load_trial_config(path: Path | str, *, time_limit_s: float = DEFAULT_TIME_LIMIT_S) -> StudyTrialConfig:
    """Read one ``trial_configs/<idx>.json``."""
    path = Path(path)
    where = str(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{where}: cannot read trial configuration ({exc})") from None
    params = doc.get("env_params") if isinstance(doc, dict) else None
    if not isinstance(params, dict):
        raise ConfigError(f"{where}: no env_params object")
    index = doc.get("trial")
    if not ((isinstance(index, int) and not isinstance(index, bool)) or index == TRAINING_TRIAL):
        raise ConfigError(f"{where}: 'trial' must be an index or {TRAINING_TRIAL!r}")

    start, goal = _position(params, "robot_position", where), _position(params, "goal_position", where)
    relative = _enum(params, "r_to_g_relative_orientation", "RGOrient", where)
    if relative not in _RG_ORIENT:
        raise ConfigError(f"{where}: unknown RGOrient member {relative!r}")
    sx, sy = _RG_ORIENT[relative]
    if math.copysign(1, goal[0] - start[0]) != sx or math.copysign(1, goal[1] - start[1]) != sy:
        raise ConfigError(f"{where}: goal {goal} is not {relative} of the start {start}")
    direction = _START_DIRECTION.get(_enum(params, "start_direction", "StartDirection", where))
    if direction is None:
        raise ConfigError(f"{where}: unknown StartDirection member")
    assistance = params.get("assistance_type")
    if assistance not in ASSISTANCE_TYPES:
        raise ConfigError(f"{where}: assistance_type must be one of {sorted(ASSISTANCE_TYPES)} (got {assistance!r})")
    turns, turn = params.get("num_turns"), params.get("location_of_turn")
    if not (isinstance(turns, int) and isinstance(turn, int)):
        raise ConfigError(f"{where}: num_turns and location_of_turn must be integers")
    name = f"argallab2020/{index}"
    try:
        trial = Trial(
            start=start,
            goal=goal,
            turns=turns,
            start_direction=direction,  # type: ignore[arg-type]
            start_mode=str(params.get("start_mode")),
            turn_corner=turn,
            goal_orientation=_number(params, "goal_orientation", where),
            start_orientation=_number(params, "robot_orientation", where),
            time_limit_s=time_limit_s,
            name=name,
        )
    except TrialError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return StudyTrialConfig(index=index, condition=ASSISTANCE_TYPES[assistance], trial=trial, path=path)


def trial_configs(pack: Path | None = None, *, include_training: bool = False) -> list[StudyTrialConfig]:
    """The study's 36 configurations in index order (and the training trial last, if asked) from the fixture pack."""
    pack = pack or fixture_pack()
    if pack is None:
        raise ConfigError("the argallab-2020 fixture pack is not present (set TELEASSIST_ARGALLAB_2020 to its folder)")
    folder = pack / "trial_configs"
    names: list[int | str] = [*STUDY_TRIALS, *([TRAINING_TRIAL] if include_training else [])]
    configs = []
    for name in names:
        config = load_trial_config(folder / f"{name}.json")
        if config.index != name:
            raise ConfigError(f"{config.path}: 'trial' is {config.index!r}, not {name!r} as the file name says")
        configs.append(config)
    return configs
