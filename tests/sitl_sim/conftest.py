"""Fixtures of the SITL tests: the loopback UDP fault tools of ``udp_faults.py``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest


def _load_udp_faults() -> ModuleType:
    name = "zerotilt_test_udp_faults"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("udp_faults.py"))
    if spec is None or spec.loader is None:
        raise ImportError("tests/sitl_sim/udp_faults.py not found")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def udp_faults() -> ModuleType:
    """The fault-tool module (``UdpFaultRelay``, ``StraySender``, ``Faults``, ``hostile_packets``)."""
    return _load_udp_faults()
