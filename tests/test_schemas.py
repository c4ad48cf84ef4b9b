"""The message contract: drift of the JSON Schema export, golden wire bytes, round trips, evolution."""

from __future__ import annotations

import os
from pathlib import Path

import msgspec
import pytest

from teleassist.schemas import MESSAGE_TYPES, STREAM_TYPES, Header, MeasuredAction, Stream, decoder, encode, stream_of, tag_of
from teleassist.schemas.examples import EXAMPLES
from teleassist.schemas.jsonschema import JSON_DIR, render

GOLDEN = Path(__file__).with_name("golden")
UPDATE = os.environ.get("TELEASSIST_UPDATE_GOLDEN") == "1"


def test_every_message_type_has_one_example_and_one_stream() -> None:
    assert sorted(tag_of(e) for e in EXAMPLES) == sorted(tag_of(t) for t in MESSAGE_TYPES)
    assert len({tag_of(t) for t in MESSAGE_TYPES}) == len(MESSAGE_TYPES)
    for t in MESSAGE_TYPES:
        assert issubclass(t, Header)
        assert t in STREAM_TYPES[stream_of(t)]


def test_json_schema_export_matches_the_structs() -> None:
    """schemas/json/ is committed; regenerate with `teleassist schemas export schemas/json`."""
    rendered = render()
    committed = {p.name: p.read_text(encoding="utf-8") for p in JSON_DIR.glob("*.json")}
    assert sorted(committed) == sorted(rendered), "schema files added or removed: re-export"
    for name, text in rendered.items():
        assert committed[name] == text, f"schemas/json/{name} drifted from the Structs: run `teleassist schemas export schemas/json`"


def test_every_field_is_documented() -> None:
    """Field docstrings or type descriptions become the schema's descriptions; none may be missing."""
    import json

    for name, text in render().items():
        if name == "index.json":
            continue
        for field, prop in json.loads(text)["properties"].items():
            if field == "type":
                continue
            assert prop.get("description"), f"{name}: field {field!r} has no docstring"


@pytest.mark.parametrize("example", EXAMPLES, ids=tag_of)
def test_golden_bytes(example: Header) -> None:
    """The wire bytes of each canonical example are pinned: a change here is a protocol change."""
    path = GOLDEN / f"{tag_of(example)}.msgpack"
    data = encode(example)
    if UPDATE or not path.exists():
        if not UPDATE:
            pytest.fail(f"missing golden file {path.name}: run with TELEASSIST_UPDATE_GOLDEN=1 once")
        path.write_bytes(data)
    assert data == path.read_bytes(), f"wire bytes of {tag_of(example)} changed"
    assert decoder(stream_of(example)).decode(path.read_bytes()) == example


@pytest.mark.parametrize("example", EXAMPLES, ids=tag_of)
def test_round_trip_through_stream_and_union_decoders(example: Header) -> None:
    data = encode(example)
    assert decoder(stream_of(example)).decode(data) == example
    assert decoder().decode(data) == example


def test_a_stream_decoder_rejects_other_streams_messages_with_the_path() -> None:
    state = next(e for e in EXAMPLES if stream_of(e) is Stream.STATE)
    with pytest.raises(msgspec.ValidationError, match=r"Invalid value 'robot_state' - at `\$.type`"):
        decoder(Stream.MEASURED).decode(encode(state))


def test_nan_and_out_of_range_values_are_rejected_at_decode() -> None:
    raw = msgspec.msgpack.encode({"type": "sip_puff_sample", "interface": "snp", "pressure": float("nan")})
    with pytest.raises(msgspec.ValidationError, match=r"at `\$.pressure`"):
        decoder(Stream.RAW).decode(raw)
    raw = msgspec.msgpack.encode({"type": "robot_state", "x": float("inf"), "y": 0.0, "theta": 0.0, "mode": "x"})
    with pytest.raises(msgspec.ValidationError, match=r"at `\$.x`"):
        decoder(Stream.STATE).decode(raw)


def test_evolution_old_reader_accepts_appended_field_and_new_reader_accepts_old_bytes() -> None:
    """The documented rule — append fields with defaults only — keeps both directions working."""

    class MeasuredActionV2(MeasuredAction, tag="measured_action", kw_only=True):
        confidence: float = 1.0

    new_bytes = msgspec.msgpack.encode(MeasuredActionV2(interface="snp", action="Soft Puff", confidence=0.5))
    old = decoder(Stream.MEASURED).decode(new_bytes)
    assert old.action == "Soft Puff"
    old_bytes = encode(MeasuredAction(interface="snp", action="Soft Sip"))
    new = msgspec.msgpack.Decoder(MeasuredActionV2).decode(old_bytes)
    assert new.action == "Soft Sip" and new.confidence == 1.0
