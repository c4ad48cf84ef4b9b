"""`teleassist sql`: DuckDB over a lake with the analysis views registered; a one-shot query or a prompt."""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from teleassist.cli import Command

DESCRIPTION = """\
Opens the lake in an in-memory DuckDB with the views of teleassist.analysis.views (sessions, trials, trial_metrics,
measured_actions, decisions, commands, robot_states, trial_events, calibration, questionnaires, …). With QUERY, runs it
and prints the result; without, reads statements from standard input (a prompt on a terminal; '.tables', '.schema VIEW',
'.help', '.quit'). Values given with --param NAME=VALUE are bound to $NAME, so a query never pastes them into SQL:
  teleassist sql --lake lake "select * from trial_metrics where participant = $p" --param p=002"""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lake", type=Path, required=True, metavar="DIR", help="lake folder (required)")
    parser.add_argument("query", nargs="?", metavar="QUERY", help="SQL to run (default: read statements from standard input)")
    parser.add_argument("--param", "-p", action="append", default=[], metavar="NAME=VALUE", help="bind VALUE (text) to $NAME (repeatable)")
    parser.add_argument(
        "--format",
        choices=("table", "csv", "json", "markdown"),
        default="table",
        help="output format; json is one object per line (default table)",
    )
    parser.add_argument(
        "--max-rows", type=int, default=200, metavar="N", help="rows printed in table and markdown format, 0 = all (default 200)"
    )


def _params(pairs: Sequence[str]) -> dict[str, str]:
    from teleassist.errors import UsageError

    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name.isidentifier():
            raise UsageError(f"--param {pair!r}: expected NAME=VALUE with NAME an identifier")
        out[name] = value
    return out


def _cell(v: Any) -> str:
    if v is None:
        return "NULL"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def render(columns: Sequence[str], rows: Sequence[Sequence[Any]], fmt: str, out: TextIO, *, max_rows: int = 200) -> None:
    """Print a result in one of the formats of ``--format``."""
    if fmt == "csv":
        w = csv.writer(out)
        w.writerow(columns)
        w.writerows(rows)
        return
    if fmt == "json":
        for row in rows:
            out.write(json.dumps(dict(zip(columns, row)), default=str) + "\n")
        return
    shown = rows if max_rows <= 0 else rows[:max_rows]
    cells = [[_cell(v) for v in row] for row in shown]
    if fmt == "markdown":
        out.write("| " + " | ".join(columns) + " |\n|" + "|".join("---" for _ in columns) + "|\n")
        for row in cells:
            out.write("| " + " | ".join(c.replace("|", "\\|") for c in row) + " |\n")
    else:
        widths = [min(60, max([len(c), *(len(r[k]) for r in cells)])) for k, c in enumerate(columns)]
        clip = lambda s, w: s if len(s) <= w else s[: w - 1] + "…"  # noqa: E731
        out.write("  ".join(clip(c, w).ljust(w) for c, w in zip(columns, widths)).rstrip() + "\n")
        out.write("  ".join("-" * w for w in widths) + "\n")
        for row in cells:
            out.write("  ".join(clip(c, w).ljust(w) for c, w in zip(row, widths)).rstrip() + "\n")
    if len(shown) < len(rows):
        out.write(f"… {len(rows) - len(shown)} more rows (--max-rows 0 prints all)\n")
    out.write(f"({len(rows)} row{'s' if len(rows) != 1 else ''})\n")


def run_query(con: Any, query: str, params: dict[str, str]) -> tuple[list[str], list[tuple[Any, ...]]]:
    """Columns and rows of ``query`` with ``params`` bound (only the names the query uses)."""
    import duckdb

    from teleassist.errors import UsageError

    used = {k: v for k, v in params.items() if re.search(rf"\${re.escape(k)}\b", query)}
    try:
        rel = con.sql(query, params=used or None)
    except duckdb.Error as exc:
        raise UsageError(f"query failed: {str(exc).splitlines()[0]}") from None
    if rel is None:  # a statement without a result (create, set, …)
        return [], []
    return list(rel.columns), rel.fetchall()


def _dot(con: Any, line: str, out: TextIO) -> bool:
    """A dot-command of the prompt; False for .quit."""
    from teleassist.analysis.views import views

    cmd, _, arg = line.strip().partition(" ")
    if cmd in (".quit", ".exit"):
        return False
    if cmd == ".tables":
        out.write("\n".join(views(con)) + "\n")
    elif cmd == ".schema" and arg.strip():
        cols, rows = run_query(
            con,
            "select column_name, data_type from information_schema.columns where table_name = $view order by ordinal_position",
            {"view": arg.strip()},
        )
        render(cols, rows, "table", out, max_rows=0)
    else:
        out.write(".tables  list the views\n.schema VIEW  its columns and types\n.quit  leave\nSQL statements end with ';'\n")
    return True


def _prompt(con: Any, params: dict[str, str], fmt: str, max_rows: int, stdin: TextIO, out: TextIO) -> int:
    """Read statements (ending with ';') and dot-commands; an error is printed and the prompt goes on."""
    from teleassist.errors import TeleassistError

    interactive = stdin.isatty()
    if interactive:
        with contextlib.suppress(ImportError):
            import readline  # noqa: F401  (line editing and history for input())
        out.write("teleassist sql: views registered; .tables lists them, .help for help, .quit to leave\n")
    buffer: list[str] = []
    status = 0
    while True:
        try:
            line = input("sql> " if not buffer else "...> ") if interactive else stdin.readline()
        except EOFError:  # Ctrl-D
            out.write("\n")
            break
        except KeyboardInterrupt:  # Ctrl-C drops the statement being typed, as in the duckdb shell
            out.write("\n")
            buffer = []
            continue
        if not interactive and not line:
            break
        if not line.strip() and not buffer:
            continue
        if not buffer and line.strip().startswith("."):
            if not _dot(con, line, out):
                break
            continue
        buffer.append(line.rstrip("\n"))
        if not line.rstrip().endswith(";"):
            continue
        statement, buffer = "\n".join(buffer), []
        try:
            cols, rows = run_query(con, statement, params)
            if cols:
                render(cols, rows, fmt, out, max_rows=max_rows)
        except TeleassistError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 1
    if buffer and "".join(buffer).strip():
        cols, rows = run_query(con, "\n".join(buffer), params)
        if cols:
            render(cols, rows, fmt, out, max_rows=max_rows)
    return status if not interactive else 0


def _run(args: argparse.Namespace) -> int:
    from teleassist.analysis.views import connect

    params = _params(args.param)
    con = connect(args.lake)
    if args.query is None:
        return _prompt(con, params, args.format, args.max_rows, sys.stdin, sys.stdout)
    cols, rows = run_query(con, args.query, params)
    if cols:
        render(cols, rows, args.format, sys.stdout, max_rows=args.max_rows)
    return 0


COMMAND = Command(help="query a lake with DuckDB (the analysis views registered)", description=DESCRIPTION, add_arguments=_add, run=_run)
