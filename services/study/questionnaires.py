"""The study's questionnaires as data: NASA-TLX (raw and pairwise weights), the post-session ranking and Likert statements.

Each instrument validates a submission into a
:class:`~teleassist.schemas.QuestionnaireResponse`. A blank stays ``None``
(never 0: the 2020 study scored blanks as 0 and biased its TLX means), and
any answer outside its scale is rejected with a sentence that names the item.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from teleassist.errors import UsageError
from teleassist.schemas import QuestionnaireResponse


class SubmissionError(UsageError):
    """A questionnaire or protocol submission that does not validate; nothing was changed."""


@dataclass(frozen=True)
class Item:
    id: str
    title: str
    prompt: str
    low: str = ""
    high: str = ""


TLX_ITEMS: tuple[Item, ...] = (
    Item("mental", "Mental demand", "How mentally demanding was the task?", "Very low", "Very high"),
    Item("physical", "Physical demand", "How physically demanding was the task?", "Very low", "Very high"),
    Item("temporal", "Temporal demand", "How hurried or rushed was the pace of the task?", "Very low", "Very high"),
    Item("performance", "Performance", "How successful were you in accomplishing what you were asked to do?", "Perfect", "Failure"),
    Item("effort", "Effort", "How hard did you have to work to accomplish your level of performance?", "Very low", "Very high"),
    Item("frustration", "Frustration", "How insecure, discouraged, irritated, stressed and annoyed were you?", "Very low", "Very high"),
)
"""NASA-TLX subscales, 0-100 in steps of 5 (Hart & Staveland); performance runs from perfect (0) to failure (100)."""

TLX_PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations([i.id for i in TLX_ITEMS], 2))
"""The 15 pairwise comparisons of the weighted TLX, item id ``a|b``; the answer is the subscale that mattered more."""

RANKING_ITEMS: tuple[Item, ...] = (
    Item("preference", "Preference", "Which condition did you prefer?", "most preferred", "least preferred"),
    Item("intuitiveness", "Intuitiveness", "Which condition was the most intuitive?", "most intuitive", "least intuitive"),
    Item("helpfulness", "Helpfulness", "Which condition helped you the most?", "most helpful", "least helpful"),
    Item("difficulty", "Difficulty", "Which condition was the most difficult?", "most difficult", "least difficult"),
)
"""Post-session rankings of the conditions (paper section VII-C); the answer lists conditions best first, joined by ``>``."""

LIKERT_STATEMENTS: tuple[Item, ...] = (
    Item("efficient", "Efficiency", "This condition helped me complete the task efficiently."),
    Item("easy", "Ease", "The robot was easy to operate in this condition."),
    Item("control", "Control", "I felt in control of the robot in this condition."),
    Item("intended", "Intent", "The robot did what I intended in this condition."),
    Item("use_again", "Acceptance", "I would use this condition in daily life."),
)
"""Post-session statements, rated per condition on 7 points (1 = strongly disagree, 7 = strongly agree); item ``<condition>:<id>``."""

LIKERT_POINTS = 7
CONDITION_TITLES = {
    "none": "No assistance",
    "filter": "Filtering: unintended commands are blocked",
    "corrective": "Corrective: unintended commands are replaced",
}


def tlx(participant: str, block: int, condition: str, values: Sequence[float | None]) -> QuestionnaireResponse:
    """A raw NASA-TLX: one value per subscale in :data:`TLX_ITEMS` order, each 0-100 or None (blank)."""
    if len(values) != len(TLX_ITEMS):
        raise SubmissionError(f"NASA-TLX needs {len(TLX_ITEMS)} values ({', '.join(i.id for i in TLX_ITEMS)}), got {len(values)}")
    for item, v in zip(TLX_ITEMS, values):
        if v is not None and not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v <= 100):
            raise SubmissionError(f"NASA-TLX {item.title}: {v!r} is not a number from 0 to 100 (leave it blank instead)")
    return QuestionnaireResponse(
        participant=participant,
        instrument="nasa_tlx",
        block=block,
        condition=condition,
        items=[i.id for i in TLX_ITEMS],
        values=[None if v is None else float(v) for v in values],
    )


def tlx_weights(participant: str, answers: Sequence[str]) -> QuestionnaireResponse:
    """The 15 comparisons in :data:`TLX_PAIRS` order; each answer is one of its pair ("" = blank)."""
    if len(answers) != len(TLX_PAIRS):
        raise SubmissionError(f"NASA-TLX weights need {len(TLX_PAIRS)} answers, got {len(answers)}")
    for (a, b), answer in zip(TLX_PAIRS, answers):
        if answer not in (a, b, ""):
            raise SubmissionError(f"NASA-TLX comparison {a} vs {b}: {answer!r} is neither of the two")
    return QuestionnaireResponse(
        participant=participant, instrument="nasa_tlx_weights", items=[f"{a}|{b}" for a, b in TLX_PAIRS], answers=list(answers)
    )


def ranking(participant: str, conditions: Sequence[str], answers: Sequence[Sequence[str]]) -> QuestionnaireResponse:
    """One rank order per :data:`RANKING_ITEMS` item: every condition exactly once, best first (an empty order = blank)."""
    if len(answers) != len(RANKING_ITEMS):
        raise SubmissionError(
            f"the ranking needs {len(RANKING_ITEMS)} orders ({', '.join(i.id for i in RANKING_ITEMS)}), got {len(answers)}"
        )
    for item, order in zip(RANKING_ITEMS, answers):
        if order and sorted(order) != sorted(conditions):
            raise SubmissionError(
                f"ranking {item.title}: rank each of {', '.join(conditions)} exactly once, got {', '.join(order) or 'nothing'}"
            )
    return QuestionnaireResponse(
        participant=participant,
        instrument="ranking",
        items=[i.id for i in RANKING_ITEMS],
        answers=[">".join(order) for order in answers],
    )


def likert_items(conditions: Sequence[str]) -> list[str]:
    """Item ids of the post-session Likert questionnaire: every statement for every condition."""
    return [f"{c}:{s.id}" for c in conditions for s in LIKERT_STATEMENTS]


def likert(participant: str, conditions: Sequence[str], values: Sequence[int | None]) -> QuestionnaireResponse:
    """Ratings 1-7 (or None) in :func:`likert_items` order."""
    items = likert_items(conditions)
    if len(values) != len(items):
        raise SubmissionError(f"the Likert questionnaire needs {len(items)} ratings, got {len(values)}")
    for item, v in zip(items, values):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= LIKERT_POINTS):
            raise SubmissionError(
                f"Likert statement {item}: {v!r} is not a whole number from 1 to {LIKERT_POINTS} (leave it blank instead)"
            )
    return QuestionnaireResponse(
        participant=participant,
        instrument="likert",
        items=items,
        values=[None if v is None else float(v) for v in values],
    )
