"""`bench sitl --parts throughput`: the subprocess that flies landings with a given tree's code."""

from pathlib import Path

import pytest

from benchmarks.bench_sitl import _component_targets, _fly_in_subprocess, throughput_figures, throughput_jobs
from companion.core.control.methods import METHOD_NAMES

REPO = Path(__file__).resolve().parents[2]
JOB = {"scenario": "calm", "method": "mpc-ne", "fidelity": "numeric", "seed": 10_000, "max_sim_s": 1.0}


def test_a_tree_given_by_path_flies_the_same_landing_as_this_one() -> None:
    (here,) = _fly_in_subprocess([JOB], None)
    (there,) = _fly_in_subprocess([JOB], str(REPO))
    assert here["job"] == JOB
    assert here["cpu_s"] > 0.0
    assert (here["outcome"], here["figures"]) == (there["outcome"], there["figures"])
    assert float.fromhex(here["figures"][4]) == pytest.approx(1.0, abs=0.02)  # the simulated time


def test_a_failing_landing_is_an_error_naming_the_tree() -> None:
    with pytest.raises(RuntimeError, match=r"(?s)landings in this tree failed: .*fidelity must be one of"):
        _fly_in_subprocess([{**JOB, "fidelity": "hologram"}], None)


@pytest.mark.parametrize("fidelity", ["fast", "render"])
def test_every_timed_component_names_code_that_exists(fidelity: str) -> None:
    """The component table patches each row's function where the landing looks it up: a row whose
    function moved would fail the bench (or time nothing)."""
    for label, _, owner, name in _component_targets(fidelity):
        assert callable(getattr(owner, name, None)), f"{label.strip()!r}: {owner!r} has no {name!r}"


def test_the_throughput_flies_every_registered_method_unless_told_which() -> None:
    jobs = throughput_jobs(METHOD_NAMES, 2, 1, 60.0)
    fast = [(j["method"], j["seed"]) for j in jobs if j["fidelity"] == "fast"]
    assert sorted(fast) == sorted((m, s) for m in METHOD_NAMES for s in (10_000, 10_001))
    assert [(j["method"], j["max_sim_s"]) for j in jobs if j["fidelity"] == "render"] == [("mpc-ne", 60.0)]
    assert {j["method"] for j in throughput_jobs(("standard",), 1, 0, 60.0)} == {"standard"}


def _fake_tree(root: Path) -> None:
    """A tree whose ``run_landing`` lands every job at once with tilt 1.5 (only the API the script uses)."""
    (root / "sitl_sim").mkdir(parents=True)
    (root / "companion" / "config").mkdir(parents=True)
    for pkg in ("sitl_sim", "companion", "companion/config"):
        (root / pkg / "__init__.py").write_text("")
    (root / "companion" / "config" / "model.py").write_text("class Config:\n    pass\n")
    (root / "sitl_sim" / "episode.py").write_text(
        "from types import SimpleNamespace\n"
        "def LandingSpec(**kw):\n    return kw\n"
        "def run_landing(spec, cfg, max_sim_s):\n"
        "    return SimpleNamespace(outcome='fake', aborts=0, tilt_deg=1.5, rel_vz_m_s=0.0, offset_m=0.0,\n"
        "                           gate_to_touchdown_s=None, sim_time_s=max_sim_s)\n"
    )


def test_a_tree_given_by_path_flies_its_own_code_whatever_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The working directory (here this repository) must not shadow the tree asked for, nor the
    other way round: each landing reports the ``sitl_sim`` it imported."""
    _fake_tree(tmp_path / "fake")
    monkeypatch.chdir(REPO)
    (there,) = _fly_in_subprocess([JOB], str(tmp_path / "fake"))
    assert there["outcome"] == "fake"
    assert Path(there["source"]).parent == (tmp_path / "fake" / "sitl_sim").resolve()
    monkeypatch.chdir(tmp_path / "fake")
    (here,) = _fly_in_subprocess([JOB], None)
    assert here["outcome"] != "fake"
    assert Path(here["source"]).parent == REPO / "sitl_sim"


def test_this_trees_landings_fly_the_config_given() -> None:
    """--throughput-config reaches the landing: a config the schema refuses fails it, naming the key."""
    (plain,) = _fly_in_subprocess([JOB], None, "")
    assert plain["outcome"] == _fly_in_subprocess([JOB], None)[0]["outcome"]
    with pytest.raises(RuntimeError, match="far_replan_s"):
        _fly_in_subprocess([JOB], None, "[control]\nfar_replan_s = 5.0\n")


def test_throughput_counts_cpu_per_landing_and_per_simulated_second() -> None:
    """Two fast landings of 2 and 4 CPU s lasting 50 and 150 simulated s: 20 landings per CPU-minute,
    30 CPU ms per simulated second; the render landing is counted apart."""

    def record(fidelity: str, cpu_s: float, sim_s: float) -> dict[str, object]:
        return {"job": {"fidelity": fidelity}, "cpu_s": cpu_s, "figures": [None] * 4 + [sim_s.hex()]}

    landed = [record("fast", 2.0, 50.0), record("render", 30.0, 60.0), record("fast", 4.0, 150.0)]
    fast = throughput_figures(landed, "fast")
    assert fast["landings"] == 2
    assert fast["landings_per_cpu_min"] == pytest.approx(20.0)
    assert fast["cpu_ms_per_sim_s"] == pytest.approx(30.0)
    assert throughput_figures(landed, "render")["cpu_ms_per_sim_s"] == pytest.approx(500.0)
