"""Polars access to the lake: one stream as a LazyFrame, and any view of :mod:`.views` as a DataFrame.

``scan`` reads ``<lake>/<stream>/*/*.parquet`` lazily with the stream's
current Arrow schema, so a file written before a field was appended yields
that column as nulls (Polars' answer to DuckDB's ``union_by_name``), and
``session`` comes from the Hive partition as text.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import polars as pl

from teleassist.lake import layout
from teleassist.lake.arrow import stream_schema
from teleassist.schemas import Stream


def scan(lake: str | Path, stream: Stream | str) -> pl.LazyFrame:
    """A stream of every session (empty with the right columns when the lake has no file of it)."""
    stream = Stream(stream)
    schema = pl.from_arrow(stream_schema(stream).empty_table()).schema
    if not any(layout.parts(Path(lake), stream)):
        return pl.LazyFrame(schema={**schema, "session": pl.String})
    return pl.scan_parquet(
        layout.glob(Path(lake), stream),
        schema=schema,
        hive_partitioning=True,
        hive_schema={"session": pl.String},
        missing_columns="insert",
        extra_columns="ignore",
    )


def view(con: duckdb.DuckDBPyConnection, name: str) -> pl.DataFrame:
    """A registered view (``trials``, ``trial_metrics``, …) as a Polars frame; the name must be one of the connection's views."""
    from teleassist.analysis.views import views
    from teleassist.errors import UsageError

    known = views(con)
    if name not in known:
        raise UsageError(f"no view {name!r}; the views are {', '.join(known)}")
    return con.table(name).pl()
