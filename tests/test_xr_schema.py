"""The XR protocol's text frames are typed both ways, and docs/xr-protocol.md holds the JSON
Schema generated from the Structs (so the document cannot drift from the code)."""

from __future__ import annotations

from pathlib import Path

import msgspec
import pytest

from hyperguider.session import Status
from hyperguider.xr import messages
from hyperguider.xr.schema import documented_schema, protocol_schema

DOC = Path(__file__).resolve().parents[1] / "docs" / "xr-protocol.md"


def test_the_documented_schema_is_the_one_the_structs_generate():
    assert documented_schema(DOC.read_text(encoding="utf-8")) == protocol_schema(), (
        "docs/xr-protocol.md's schema is stale: run "
        "`python -m hyperguider.xr.schema docs/xr-protocol.md`"
    )


def test_the_schema_names_every_message_type_both_ways():
    schema = protocol_schema()
    tags = {
        d["properties"]["type"]["enum"][0]
        for d in schema["$defs"].values()
        if "type" in d.get("properties", {})
    }
    assert {"set_goal", "move_obstacle", "ping"} <= tags  # client → server
    assert {"hello", "state", "status", "ack", "error", "notice", "pong"} <= tags
    assert schema["$defs"]["StatusUpdate"]["properties"]["status"] == {"$ref": "#/$defs/Status"}
    assert set(schema["$defs"]["Status"]["enum"]) == {s.value for s in Status}


def test_server_messages_encode_as_the_documented_text_and_round_trip():
    ack = messages.Ack(ref=4, what="undo", result=True, version=7)
    assert messages.encode(ack) == (
        '{"type":"ack","ref":4,"what":"undo","result":true,"version":7}'
    )
    assert messages.decode(messages.encode(ack)) == ack
    status = messages.StatusUpdate(
        version=1, status=Status.PLANNING, detail="", row=None, progress=None, iterations=0
    )
    assert '"status":"planning"' in messages.encode(status)


def test_a_malformed_server_message_is_refused_by_the_structs():
    with pytest.raises(msgspec.ValidationError):
        messages.decode(
            '{"type":"status","version":1,"status":"asleep","detail":"",'
            '"row":null,"progress":null,"iterations":0}'
        )
    with pytest.raises(msgspec.ValidationError):
        messages.decode('{"type":"hello","protocol":1,"epoch":0,"version":0,"extra":1}')
