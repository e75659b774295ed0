"""Wind statistics: mean, Dryden intensities and correlation time, gusts."""

from __future__ import annotations

import math

import numpy as np

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.config.sections.sim import SimConfig
from sitl_sim.wind import WindField, dryden_intensities


def sim_cfg(**kw: object) -> SimConfig:
    data = config_to_mapping(Config())
    data["sim"].update(kw)
    return config_from_mapping(data).sim


def series(cfg: SimConfig, duration_s: float, alt_m: float, dt_s: float = 0.02) -> np.ndarray:
    w = WindField(cfg, seed=cfg.seed)
    n = int(duration_s / dt_s)
    out = np.empty((n, 3))
    for k in range(n):
        out[k] = w.step((k + 1) * dt_s, dt_s, alt_m)
    return out


def test_turbulence_has_the_dryden_mean_intensity_and_correlation_time() -> None:
    cfg = sim_cfg(wind_mean_m_s=10.0, wind_from_rad=0.0, gust_rate_hz=0.0, seed=3)
    alt = 10.0
    w = series(cfg, 3000.0, alt)
    su, sw, lu, _lw, _ = dryden_intensities(10.0, alt)
    # blowing from the north: towards the south, mean north component -10 m/s
    assert abs(w[:, 0].mean() + 10.0) < 0.25, f"mean north {w[:, 0].mean():.2f} m/s, expected -10"
    assert abs(w[:, 1].mean()) < 0.25
    assert abs(w[:, 2].mean()) < 0.1
    assert abs(w[:, 0].std() / su - 1.0) < 0.1, f"sigma_u {w[:, 0].std():.2f} vs Dryden {su:.2f} m/s"
    assert abs(w[:, 1].std() / su - 1.0) < 0.1
    assert abs(w[:, 2].std() / sw - 1.0) < 0.1, f"sigma_w {w[:, 2].std():.2f} vs Dryden {sw:.2f} m/s"
    # first-order process: autocorrelation at lag L_u / V is exp(-1)
    lag = round(lu / 10.0 / 0.02)
    u = w[:, 0] - w[:, 0].mean()
    rho = float(np.dot(u[:-lag], u[lag:]) / np.dot(u, u))
    assert abs(rho - math.exp(-1.0)) < 0.08, f"autocorrelation at L/V: {rho:.2f}, expected 0.37"


def test_no_wind_is_still_air_and_direction_follows_the_config() -> None:
    assert np.all(series(sim_cfg(wind_mean_m_s=0.0), 20.0, 10.0) == 0.0)
    w = series(
        sim_cfg(wind_mean_m_s=6.0, wind_from_rad=math.pi / 2, turbulence_scale=0.0, gust_rate_hz=0.0),
        5.0,
        10.0,
    )
    np.testing.assert_allclose(w[-1], (0.0, -6.0, 0.0), atol=1e-9)  # from the east: blows west


def test_gusts_are_one_minus_cosine_bumps_bounded_by_the_configured_fraction() -> None:
    cfg = sim_cfg(wind_mean_m_s=10.0, turbulence_scale=0.0, gust_rate_hz=0.1, gust_max_fraction=0.4, seed=1)
    w = series(cfg, 600.0, 10.0)
    speed = np.hypot(w[:, 0], w[:, 1])
    excess = speed - 10.0
    assert excess.min() > -1e-9
    assert excess.max() <= 0.4 * 10.0 + 1e-9
    starts = np.flatnonzero((excess[1:] > 1e-6) & (excess[:-1] <= 1e-6))
    assert 30 <= len(starts) <= 90, f"{len(starts)} gusts in 600 s at 0.1 Hz"


def test_same_seed_same_wind() -> None:
    cfg = sim_cfg(wind_mean_m_s=8.0, seed=11)
    np.testing.assert_array_equal(series(cfg, 30.0, 5.0), series(cfg, 30.0, 5.0))
