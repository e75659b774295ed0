"""docs/foxglove-layout.json opens a flight log: every topic and message field it shows is logged."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from companion.io.flight_log import Topic, build_typestore
from companion.io.flight_log.messages import TOPIC_TYPES

LAYOUT = Path(__file__).parents[3] / "docs" / "foxglove-layout.json"


def message_paths(node: Any) -> Iterator[str]:
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("value", "topicPath") and isinstance(value, str) and value.startswith("/"):
                yield value
            else:
                yield from message_paths(value)
    elif isinstance(node, list):
        for item in node:
            yield from message_paths(item)


def field_type(store: Any, typename: str, path: list[str]) -> str:
    """The type at ``path`` inside ``typename`` (raises KeyError for a field it does not have)."""
    for name in path:
        fields = dict(store.fielddefs[typename][1])
        _kind, spec = fields[name]
        typename = spec if isinstance(spec, str) else spec[0]
    return typename


def test_the_layout_panels_reference_logged_topics_and_fields() -> None:
    doc = json.loads(LAYOUT.read_text())
    store = build_typestore()
    paths = list(message_paths(doc["configById"]))
    assert len(paths) >= 8
    for p in paths:
        topic, *fields = p.split(".")
        assert topic in TOPIC_TYPES, p
        field_type(store, TOPIC_TYPES[topic], fields)
    image = doc["configById"]["Image!camera"]["imageMode"]
    assert image["imageTopic"] == Topic.CAMERA_IMAGE
    assert image["calibrationTopic"] == Topic.CAMERA_INFO
    assert doc["configById"]["RosOut!textlog"]["topicToRender"] == Topic.ROSOUT
    assert {"frame:base_link", "frame:deck"} <= set(doc["configById"]["3D!zerotilt"]["transforms"])


def test_every_panel_is_placed_in_the_layout() -> None:
    doc = json.loads(LAYOUT.read_text())

    def leaves(node: Any) -> Iterator[str]:
        if isinstance(node, str):
            yield node
        else:
            yield from leaves(node["first"])
            yield from leaves(node["second"])

    assert sorted(leaves(doc["layout"])) == sorted(doc["configById"])


def test_a_misspelt_field_would_be_caught() -> None:
    with pytest.raises(KeyError):
        field_type(build_typestore(), TOPIC_TYPES[Topic.DECK_OBSERVATION], ["roll_deg"])
