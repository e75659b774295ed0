"""End-to-end tiny campaigns with a test double of the episode (the command line flies the real one)."""

import json
import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from companion.config.model import Config
from sitl_sim.campaign.backends import Backend, InlineBackend, LocalPoolBackend
from sitl_sim.campaign.grid import CampaignGrid, LandingKey, landing_seed
from sitl_sim.campaign.results import read_results
from sitl_sim.campaign.runner import CampaignRun, longest_first, run_campaign
from sitl_sim.campaign.tasks import LandingFn

GRID = CampaignGrid(
    scenarios=("harsh",),
    winds_m_s=(7.0,),
    methods=("mpc-ne", "standard"),
    fidelities=("numeric",),
    landings=4,
    seed=3,
)
BAD_SEED = landing_seed(3, 2)  # landing 2 of GRID


@dataclass(frozen=True, kw_only=True)
class FakeResult:
    """The attributes of the episode's LandingResult."""

    outcome: str
    tilt_deg: float | None
    rel_vz_m_s: float | None
    offset_m: float | None
    gate_to_touchdown_s: float | None
    aborts: int
    wave_offs: int = 0
    sim_time_s: float
    wall_time_s: float
    mpc_p99_ms: float | None = 1.0
    detail: str = "fake"


def fake_landing(key: LandingKey, cfg: Config) -> FakeResult:
    """A seeded pure function of the landing's key, like run_landing: tilt grows from oracle to standard."""
    entropy = [
        key.seed,
        zlib.crc32(key.method.encode()),
        zlib.crc32(key.scenario.encode()),
        int(key.wind_m_s),
    ]
    rng = np.random.default_rng(entropy)
    scale_deg = {"oracle": 3.0, "mpc-ne": 5.0, "shrinking-horizon": 9.0, "standard": 14.0}[key.method]
    tilt_deg = abs(float(rng.normal(0.0, scale_deg)))
    offset_m = abs(float(rng.normal(0.0, 0.15)))
    outcome = "missed" if offset_m > 0.3 else "tipped" if tilt_deg > 20.0 else "landed"
    gate_s = float(rng.uniform(5.0, 60.0))
    return FakeResult(
        outcome=outcome,
        tilt_deg=tilt_deg,
        rel_vz_m_s=float(rng.normal(0.3, 0.1)),
        offset_m=offset_m,
        gate_to_touchdown_s=gate_s,
        aborts=int(rng.integers(0, 2)),
        sim_time_s=gate_s + 20.0,
        wall_time_s=0.01,
    )


def raising_landing(key: LandingKey, cfg: Config) -> FakeResult:
    if key.seed == BAD_SEED and key.method == "standard":
        raise RuntimeError(f"estimator diverged on seed {key.seed}")
    return fake_landing(key, cfg)


def crashing_landing(key: LandingKey, cfg: Config) -> FakeResult:
    if key.seed == BAD_SEED and key.method == "standard":
        os._exit(3)  # a segfault or the OOM killer, as the pool sees it
    if key.seed == BAD_SEED and key.method == "mpc-ne":
        while True:  # a hang (in Python): only the wall-clock limit ends it
            pass
    return fake_landing(key, cfg)


class InterruptAfter:
    """Ctrl-C after ``n`` landings (inline only: it counts in this process)."""

    def __init__(self, n: int) -> None:
        self.left = n

    def __call__(self, key: LandingKey, cfg: Config) -> FakeResult:
        if self.left == 0:
            raise KeyboardInterrupt
        self.left -= 1
        return fake_landing(key, cfg)


@pytest.fixture
def spawnable(monkeypatch: pytest.MonkeyPatch) -> None:
    """Spawned workers import this module by its name (tests.sitl_sim...): put the repo on sys.path."""
    monkeypatch.syspath_prepend(str(Path(__file__).parents[3]))


def _comparable(out_dir: Path) -> list[dict[str, object]]:
    """results.jsonl without what depends on the machine (wall time, pool size), in key order."""
    rows = [r.to_json() for r in sorted(read_results(out_dir / "results.jsonl"), key=lambda r: r.key)]
    for row in rows:
        del row["wall_time_s"], row["workers"], row["mpc_p99_ms"], row["run"], row["run_wall_s"]
    return rows


def _run(
    out_dir: Path,
    backend: Backend,
    landing: LandingFn = fake_landing,
    *,
    retry_errors: bool = False,
    wall_limit_s: float | None = None,
) -> CampaignRun:
    return run_campaign(
        GRID,
        Config(),
        out_dir=out_dir,
        backend=backend,
        landing=landing,
        retry_errors=retry_errors,
        wall_limit_s=wall_limit_s,
    )


def test_local_pool_and_inline_fly_the_same_landings(tmp_path: Path, spawnable: None) -> None:
    run = _run(tmp_path / "pool", LocalPoolBackend(2))
    _run(tmp_path / "inline", InlineBackend())
    assert (run.flown, run.errors) == (8, 0)
    rows = _comparable(tmp_path / "pool")
    assert len(rows) == 8 == len({json.dumps(r["spec"]) for r in rows})
    assert rows == _comparable(tmp_path / "inline")
    summary = json.loads((tmp_path / "pool" / "summary.json").read_text(encoding="utf-8"))
    assert [(c["method"], c["n"]) for c in summary["cells"]] == [("mpc-ne", 4), ("standard", 4)]
    assert all(r.workers == 2 for r in read_results(tmp_path / "pool" / "results.jsonl"))


def test_dask_local_cluster_gives_identical_results(tmp_path: Path, spawnable: None) -> None:
    distributed = pytest.importorskip("distributed")
    from sitl_sim.campaign.backends import DaskBackend

    _run(tmp_path / "local", InlineBackend())
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None
        ) as cluster,
    ):
        backend = DaskBackend.connect(cluster.scheduler_address)
        assert backend.workers == 2
        try:
            run = _run(tmp_path / "dask", backend, landing=raising_landing)
        finally:
            backend.close()
    assert run.errors == 1
    dask_rows = _comparable(tmp_path / "dask")
    (error,) = [r for r in dask_rows if r["outcome"] == "error"]
    assert str(error["error"]).startswith(f"RuntimeError: estimator diverged on seed {BAD_SEED}")
    local_rows = [r for r in _comparable(tmp_path / "local") if r["spec"] != error["spec"]]
    assert [r for r in dask_rows if r["outcome"] != "error"] == local_rows


def test_a_dead_worker_is_blamed_alone_and_a_hang_is_cut_off(tmp_path: Path, spawnable: None) -> None:
    run = _run(tmp_path, LocalPoolBackend(2), landing=crashing_landing, wall_limit_s=1.0)
    records = {r.key: r for r in read_results(tmp_path / "results.jsonl")}
    assert run.flown == 8
    assert len(records) == 8
    errors = {r.key.method: str(r.error) for r in records.values() if r.is_error}
    assert {r.key.seed for r in records.values() if r.is_error} == {BAD_SEED}
    assert errors["standard"].startswith("WorkerDied")
    assert errors["mpc-ne"].startswith(
        "WallClockLimitError: the landing exceeded its wall-clock limit of 1 s"
    )


def test_resume_after_interruption_flies_only_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, InlineBackend(), landing=InterruptAfter(3))
    assert len(read_results(tmp_path / "results.jsonl")) == 3
    assert (tmp_path / "summary.md").exists()  # a partial summary is written on the way out
    with (tmp_path / "results.jsonl").open("a", encoding="utf-8") as f:
        f.write('{"spec": {"scen')  # and the kill tore the line being written
    run = _run(tmp_path, InlineBackend())
    assert (run.skipped, run.flown) == (3, 5)
    again = _run(tmp_path, InlineBackend())
    assert (again.skipped, again.flown) == (8, 0)
    _run(tmp_path / "straight", InlineBackend())
    assert _comparable(tmp_path) == _comparable(tmp_path / "straight")


def test_errors_are_kept_on_resume_and_retried_on_request(tmp_path: Path) -> None:
    first = _run(tmp_path, InlineBackend(), landing=raising_landing)
    assert first.errors == 1
    assert _run(tmp_path, InlineBackend()).flown == 0
    retried = _run(tmp_path, InlineBackend(), retry_errors=True)
    assert (retried.flown, retried.errors) == (1, 0)
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert (summary["errors"], summary["landings"]) == (0, 8)
    assert len((tmp_path / "results.jsonl").read_text(encoding="utf-8").splitlines()) == 9


def test_two_real_numeric_landings_in_calm_seas(tmp_path: Path) -> None:
    """The real episode (sitl_sim.episode.run_landing) through the campaign: same results in this
    process and in a pool of spawned workers."""
    grid = CampaignGrid(
        scenarios=("calm",),
        winds_m_s=(0.0,),
        methods=("mpc-ne",),
        fidelities=("numeric",),
        landings=2,
        seed=0,
    )
    run = run_campaign(grid, Config(), out_dir=tmp_path, backend=InlineBackend())
    run_campaign(grid, Config(), out_dir=tmp_path / "pool", backend=LocalPoolBackend(2))
    assert _comparable(tmp_path) == _comparable(tmp_path / "pool")
    records = read_results(tmp_path / "results.jsonl")
    assert (run.flown, len(records)) == (2, 2)
    assert all(r.error is None for r in records), [r.error for r in records]
    for r in records:
        assert r.outcome == "landed", r.detail
        assert r.tilt_deg is not None
        assert r.tilt_deg < 10.0
        assert 0.0 < r.sim_time_s < 240.0
    (cell,) = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))["cells"]
    assert cell["within_deg"]["10"] == 1.0


def test_an_unreachable_scheduler_is_a_clear_error() -> None:
    pytest.importorskip("distributed")
    from sitl_sim.campaign.backends import DaskBackend
    from sitl_sim.campaign.errors import ClusterError

    with pytest.raises(ClusterError, match=r"cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        DaskBackend.connect("tcp://127.0.0.1:9", timeout_s=0.5)


def test_slow_methods_start_first_within_each_landing_and_records_carry_their_run_time(
    tmp_path: Path,
) -> None:
    grid = CampaignGrid(
        scenarios=("harsh",),
        winds_m_s=(7.0,),
        methods=("shrinking-horizon", "mpc-ne", "standard"),
        fidelities=("fast",),
        landings=2,
        seed=3,
    )
    order = [
        (grid.landing_keys().index(k) // 3, k.method)
        for k in longest_first(list(grid.landing_keys()), grid.landing_keys())
    ]
    assert order == [
        (0, "standard"),
        (0, "mpc-ne"),
        (0, "shrinking-horizon"),
        (1, "standard"),
        (1, "mpc-ne"),
        (1, "shrinking-horizon"),
    ]
    ticks = iter(float(t) for t in range(100))
    run = run_campaign(
        grid,
        Config(),
        out_dir=tmp_path,
        backend=InlineBackend(),
        landing=fake_landing,
        clock=lambda: next(ticks),
    )
    records = read_results(tmp_path / "results.jsonl")
    assert [r.key.method for r in records[:3]] == ["standard", "mpc-ne", "shrinking-horizon"]
    assert len({r.run for r in records}) == 1
    run_times = [r.run_wall_s for r in records]
    assert run_times == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]  # one clock tick per landing after the start
    assert run.elapsed_s == 7.0
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["landings_per_minute"] == {"fast": pytest.approx(60.0 * 6 / 6.0)}


def test_the_order_within_a_landing_follows_the_registry_s_relative_cost(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from dataclasses import replace as replaced
    from types import MappingProxyType

    from companion.core.control import methods
    from sitl_sim.campaign import runner

    registry = dict(methods.LANDING_METHODS)
    registry["mpc-ne"] = replaced(registry["mpc-ne"], relative_cost=9.0)  # now the slowest
    monkeypatch.setattr(runner, "LANDING_METHODS", MappingProxyType(registry))
    keys = [
        LandingKey(scenario="harsh", wind_m_s=7.0, method=m, fidelity="fast", seed=1)
        for m in ("shrinking-horizon", "no-such-method", "standard", "mpc-ne")
    ]
    order = [k.method for k in longest_first(keys, tuple(keys))]
    assert order == ["mpc-ne", "standard", "shrinking-horizon", "no-such-method"]


def dying_landing(key: LandingKey, cfg: Config) -> FakeResult:
    """Kills the worker process flying it, the first time only (a marker file remembers)."""
    if key.seed == BAD_SEED and key.method == "standard":
        marker = Path(os.environ["ZEROTILT_TEST_MARKER_DIR"]) / "killed-once"
        if not marker.exists():
            marker.write_text("x", encoding="utf-8")
            os._exit(9)  # the worker process is gone mid-landing, as when its host dies
    return fake_landing(key, cfg)


def test_a_dask_worker_lost_mid_campaign_loses_nothing_and_counts_nothing_twice(
    tmp_path: Path, spawnable: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    from sitl_sim.campaign.backends import DaskBackend

    monkeypatch.setenv("ZEROTILT_TEST_MARKER_DIR", str(tmp_path))
    _run(tmp_path / "local", InlineBackend())
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        backend = DaskBackend.connect(cluster.scheduler_address)
        try:
            run = _run(tmp_path / "dask", backend, landing=dying_landing)
        finally:
            backend.close()
    assert (tmp_path / "killed-once").exists()  # a worker really died during the campaign
    assert (run.flown, run.errors) == (8, 0)
    records = read_results(tmp_path / "dask" / "results.jsonl")
    assert len(records) == 8 == len({r.key for r in records})  # every landing once, none twice
    assert _comparable(tmp_path / "dask") == _comparable(tmp_path / "local")
