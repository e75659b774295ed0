"""The local pool's worker environment (one BLAS thread unless the user says otherwise)."""

import os
from dataclasses import replace
from pathlib import Path

import pytest

from companion.config.model import Config
from sitl_sim.campaign.backends import WORKER_THREAD_ENV, LocalPoolBackend, worker_environment
from sitl_sim.campaign.grid import LandingKey
from tests.sitl_sim.campaign.test_runner import FakeResult, fake_landing

KEY = LandingKey(scenario="harsh", wind_m_s=7.0, method="mpc-ne", fidelity="fast", seed=5)


def blas_threads_landing(key: LandingKey, cfg: Config) -> FakeResult:
    """Reports the worker's OPENBLAS_NUM_THREADS in its detail."""
    return replace(fake_landing(key, cfg), detail=os.environ.get("OPENBLAS_NUM_THREADS", "unset"))


def test_the_environment_gains_only_what_the_user_did_not_set_and_loses_it_after(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("ZT_TEST_MINE", "7")
    with worker_environment({"OPENBLAS_NUM_THREADS": "1", "ZT_TEST_MINE": "1"}):
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
        assert os.environ["ZT_TEST_MINE"] == "7"  # the user's own setting wins
    assert "OPENBLAS_NUM_THREADS" not in os.environ
    assert os.environ["ZT_TEST_MINE"] == "7"


def test_pool_workers_start_with_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(Path(__file__).parents[3]))  # spawned workers import this module
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    (record,) = LocalPoolBackend(1).run(blas_threads_landing, [KEY], Config())
    assert record.detail == WORKER_THREAD_ENV["OPENBLAS_NUM_THREADS"] == "1"
    assert "OPENBLAS_NUM_THREADS" not in os.environ
