"""Questionnaires: NASA-TLX (raw and weighted), 7-point Likert statements and post-session rankings.

The instruments are those of :class:`teleassist.schemas.QuestionnaireResponse`:

- ``nasa_tlx``: six subscales 0-100. The raw TLX is their mean. A blank
  subscale is **flagged**, not scored: ``raw_tlx`` and ``weighted_tlx`` are
  null for a response with a blank, ``blanks`` / ``blank_items`` say which,
  and ``raw_tlx_blank_as_zero`` is the sum / 6 the 2020 study computed
  (blanks counted as 0), kept for comparison only.
- ``nasa_tlx_weights``: the 15 pairwise comparisons (items ``a|b``, answers the
  subscale chosen). A subscale's weight is how often it was chosen (0-5, 15
  in all); the weighted TLX is Σ weight × rating / 15. The weights used for a
  TLX response are the participant's from the same session and block, else
  their post-session (block -1) ones, else their latest in the session. An
  incomplete or inconsistent comparison set is flagged and not used.
- ``likert``: statements rated 1 (strongly disagree) … 7 (strongly agree),
  mapped to ``score`` = rating − 4, i.e. +3 (strongly agree) … −3 (strongly
  disagree); a rating that is not an integer in 1-7 is flagged, not scored.
- ``ranking``: per item (preference, intuitiveness, helpfulness, difficulty)
  the conditions in rank order, ``corrective>filter>none``; rank 1 is first.
"""

from __future__ import annotations

import itertools
import math

import duckdb
import polars as pl

from teleassist.analysis.metrics import CONDITIONS
from teleassist.schemas.study import TLX_SUBSCALES

TLX_ITEMS = TLX_SUBSCALES
TLX_PAIRS: frozenset[frozenset[str]] = frozenset(frozenset(p) for p in itertools.combinations(TLX_ITEMS, 2))
RANKING_ITEMS: tuple[str, ...] = ("preference", "intuitiveness", "helpfulness", "difficulty")
LIKERT_MIDPOINT = 4

_QUERY = 'select session, participant, instrument, block, condition, items, "values", answers, t_ns, seq from questionnaires where instrument = $instrument order by session, t_ns, seq'


def responses(con: duckdb.DuckDBPyConnection, instrument: str) -> list[dict]:
    """Every response of one instrument, oldest first (the instrument is a bound parameter)."""
    return con.sql(_QUERY, params={"instrument": instrument}).pl().to_dicts()


def tlx_weights(row: dict) -> tuple[dict[str, int] | None, str]:
    """Weights from one ``nasa_tlx_weights`` response, or None and why it cannot be used."""
    items, answers = row["items"] or [], row["answers"] or []
    if len(items) != len(answers):
        return None, f"{len(items)} comparisons but {len(answers)} answers"
    pairs, weights = set(), dict.fromkeys(TLX_ITEMS, 0)
    for item, answer in zip(items, answers):
        pair = frozenset(item.split("|"))
        if len(pair) != 2 or not pair <= set(TLX_ITEMS):
            return None, f"comparison {item!r} is not a pair of TLX subscales"
        if pair in pairs:
            return None, f"comparison {item!r} appears twice"
        if answer not in pair:
            return None, f"answer {answer!r} to {item!r} is blank or not one of the pair"
        pairs.add(pair)
        weights[answer] += 1
    if pairs != TLX_PAIRS:
        return None, f"{len(TLX_PAIRS) - len(pairs)} of the 15 comparisons are missing"
    return weights, ""


def _weights_for(row: dict, weights: list[tuple[dict, dict[str, int]]]) -> tuple[dict[str, int] | None, int | None]:
    mine = [(w, v) for w, v in weights if w["session"] == row["session"] and w["participant"] == row["participant"]]
    for pick in ([m for m in mine if m[0]["block"] == row["block"]], [m for m in mine if m[0]["block"] == -1], mine):
        if pick:
            w, v = pick[-1]
            return v, w["block"]
    return None, None


def tlx(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
    """One row per NASA-TLX response: subscales, blanks, raw, study-style and weighted scores, flags."""
    weights, bad = [], []
    for w in responses(con, "nasa_tlx_weights"):
        v, why = tlx_weights(w)
        if v is None:
            bad.append((w, why))
        else:
            weights.append((w, v))
    rows = []
    for r in responses(con, "nasa_tlx"):
        values = dict(zip(r["items"] or [], r["values"] or []))
        flags = [f"unknown item {k!r}" for k in values if k not in TLX_ITEMS]
        ratings = {k: values.get(k) for k in TLX_ITEMS}
        blank = [k for k, v in ratings.items() if v is None or (isinstance(v, float) and math.isnan(v))]
        filled = [v for k, v in ratings.items() if k not in blank]
        w, wblock = _weights_for(r, weights)
        complete = not blank
        weighted = sum(w[k] * ratings[k] for k in TLX_ITEMS) / 15 if complete and w is not None else None  # type: ignore[operator]
        if w is None and any(b[0]["session"] == r["session"] and b[0]["participant"] == r["participant"] for b in bad):
            flags.append(
                "weights unusable: " + next(why for b, why in bad if b["session"] == r["session"] and b["participant"] == r["participant"])
            )
        if blank:
            flags.append(f"blank: {', '.join(blank)}")
        rows.append(
            {
                "session": r["session"],
                "participant": r["participant"],
                "block": r["block"],
                "condition": r["condition"],
                **{k: ratings[k] for k in TLX_ITEMS},
                "blanks": len(blank),
                "blank_items": ",".join(blank),
                "raw_tlx": sum(filled) / len(TLX_ITEMS) if complete else None,
                "raw_tlx_blank_as_zero": sum(filled) / len(TLX_ITEMS),
                "weighted_tlx": weighted,
                "weights_block": wblock,
                "flags": "; ".join(flags),
            }
        )
    schema = {
        "session": pl.String,
        "participant": pl.String,
        "block": pl.Int64,
        "condition": pl.String,
        **{k: pl.Float64 for k in TLX_ITEMS},
        "blanks": pl.Int64,
        "blank_items": pl.String,
        "raw_tlx": pl.Float64,
        "raw_tlx_blank_as_zero": pl.Float64,
        "weighted_tlx": pl.Float64,
        "weights_block": pl.Int64,
        "flags": pl.String,
    }
    return pl.DataFrame(rows, schema=schema)


def likert(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
    """One row per Likert statement answered: rating 1-7 and score +3 … −3 (null and flagged when not a valid rating)."""
    rows = []
    for r in responses(con, "likert"):
        for item, value in itertools.zip_longest(r["items"] or [], r["values"] or []):
            valid = value is not None and float(value).is_integer() and 1 <= value <= 7
            rows.append(
                {
                    "session": r["session"],
                    "participant": r["participant"],
                    "block": r["block"],
                    "condition": r["condition"],
                    "item": item,
                    "rating": value,
                    "score": (value - LIKERT_MIDPOINT) if valid else None,
                    "flag": "" if valid else ("blank" if value is None else f"rating {value!r} is not an integer 1-7"),
                }
            )
    schema = {
        "session": pl.String,
        "participant": pl.String,
        "block": pl.Int64,
        "condition": pl.String,
        "item": pl.String,
        "rating": pl.Float64,
        "score": pl.Float64,
        "flag": pl.String,
    }
    return pl.DataFrame(rows, schema=schema)


def rankings(con: duckdb.DuckDBPyConnection) -> pl.DataFrame:
    """One row per (response, item, condition): the rank given (1 = first), flagged when the ranking is malformed."""
    rows = []
    for r in responses(con, "ranking"):
        for item, answer in itertools.zip_longest(r["items"] or [], r["answers"] or []):
            order = [c.strip() for c in (answer or "").split(">") if c.strip()]
            who = {"session": r["session"], "participant": r["participant"], "item": item}
            if not order:
                rows.append({**who, "condition": None, "rank": None, "flag": "blank"})
                continue
            flag = "" if len(set(order)) == len(order) else f"ranking {answer!r} repeats a condition"
            rows += [{**who, "condition": c, "rank": None if flag else rank, "flag": flag} for rank, c in enumerate(order, start=1)]
    schema = {
        "session": pl.String,
        "participant": pl.String,
        "item": pl.String,
        "condition": pl.String,
        "rank": pl.Int64,
        "flag": pl.String,
    }
    return pl.DataFrame(rows, schema=schema)


def _ordered(frame: pl.DataFrame, *by: str) -> pl.DataFrame:
    order = {c: k for k, c in enumerate(CONDITIONS)}
    return (
        frame.with_columns(pl.col("condition").replace_strict(order, default=len(order)).alias("_o"))
        .sort(*by, "_o", "condition")
        .drop("_o")
    )


def tlx_summary(scores: pl.DataFrame) -> pl.DataFrame:
    """Per condition: responses, complete ones, raw and weighted TLX mean and sd."""
    return _ordered(
        scores.group_by("condition").agg(
            pl.len().alias("responses"),
            (pl.col("blanks") == 0).sum().alias("complete"),
            pl.col("raw_tlx").mean().alias("raw_mean"),
            pl.col("raw_tlx").std().alias("raw_sd"),
            pl.col("weighted_tlx").mean().alias("weighted_mean"),
            pl.col("weighted_tlx").std().alias("weighted_sd"),
            pl.col("weighted_tlx").count().alias("weighted_n"),
        )
    )


def likert_summary(answers: pl.DataFrame) -> pl.DataFrame:
    """Per statement and condition: answers, mean and sd of the +3 … −3 score (Figure 8)."""
    return _ordered(
        answers.group_by("item", "condition").agg(
            pl.col("score").count().alias("n"), pl.col("score").mean().alias("mean"), pl.col("score").std().alias("sd")
        ),
        "item",
    )


def ranking_summary(ranks: pl.DataFrame) -> pl.DataFrame:
    """Per ranking item and condition: rankings, mean rank and how often it was ranked first."""
    valid = ranks.filter(pl.col("rank").is_not_null())
    return _ordered(
        valid.group_by("item", "condition").agg(
            pl.len().alias("n"), pl.col("rank").mean().alias("mean_rank"), (pl.col("rank") == 1).sum().alias("first")
        ),
        "item",
    )
