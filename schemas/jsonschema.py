"""JSON Schema generated from the Structs (the Structs are the source of truth)."""

from __future__ import annotations

import ast
import inspect
import itertools
import json
from functools import cache
from pathlib import Path

import msgspec

from teleassist.schemas.examples import EXAMPLES
from teleassist.schemas.registry import MESSAGE_TYPES, tag_of

JSON_DIR = Path(__file__).with_name("json")
"""Where the exported schemas are committed; tests fail when they drift from the Structs."""


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Field docstrings (the string literal after a field) of a Struct and its bases.

    They are the human documentation of each field; the export carries them as
    JSON Schema ``description`` so the schema files need no second copy.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass.__module__.split(".")[0] != "teleassist":
            continue
        body = ast.parse(inspect.getsource(klass)).body[0].body  # type: ignore[attr-defined]
        for node, nxt in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[node.target.id] = inspect.cleandoc(nxt.value.value)
    return docs


def render() -> dict[str, str]:
    """Every file of the export, by file name: one schema per message and an index."""
    examples = {tag_of(e): json.loads(msgspec.json.encode(e)) for e in EXAMPLES}
    files: dict[str, str] = {}
    index = {"title": "teleassist bus messages", "messages": {}}
    for cls in MESSAGE_TYPES:
        tag = tag_of(cls)
        (_schema,), components = msgspec.json.schema_components([cls], ref_template="#/$defs/{name}")
        body = components[cls.__name__]
        for name, text in field_docs(cls).items():
            body["properties"][name]["description"] = text
        doc = {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"teleassist/{tag}.json",
            "title": cls.__name__,
            **body,
            "$defs": {k: v for k, v in components.items() if k != cls.__name__},
            "examples": [examples[tag]],
        }
        if not doc["$defs"]:
            del doc["$defs"]
        files[f"{tag}.json"] = json.dumps(doc, indent=2, sort_keys=True) + "\n"
        index["messages"][tag] = {"title": cls.__name__, "schema": f"{tag}.json"}
    files["index.json"] = json.dumps(index, indent=2, sort_keys=True) + "\n"
    return files


def export(directory: Path) -> list[Path]:
    """Write the export into ``directory`` (created if needed); returns the paths written."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in render().items():
        path = directory / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
