from __future__ import annotations

import io
import json
import logging

from companion.io.log_setup import configure_logging


def test_json_lines_carry_extra_fields() -> None:
    stream = io.StringIO()
    configure_logging("INFO", json_lines=True, stream=stream)
    logging.getLogger("zerotilt.test").info("transition", extra={"from_state": "gather", "to_state": "land"})
    doc = json.loads(stream.getvalue().strip())
    assert doc["msg"] == "transition"
    assert doc["from_state"] == "gather"
    assert doc["level"] == "INFO"


def test_text_format_is_key_value_and_level_filters() -> None:
    stream = io.StringIO()
    configure_logging("WARNING", stream=stream)
    log = logging.getLogger("zerotilt.test")
    log.info("hidden")
    log.warning("pad lost", extra={"lost_s": 1.5})
    out = stream.getvalue()
    assert "hidden" not in out
    assert "WARNING zerotilt.test: pad lost lost_s=1.5" in out
