"""Mode identification: clean signals recover their modes; uneven sampling does not bias them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.config.sections.waves import WavesConfig
from companion.core.waves.errors import WindowError
from companion.core.waves.identify import identify_ar, identify_fft, identify_lsq
from companion.core.waves.methods.ar import ArConfig
from companion.core.waves.methods.lsq_kf import LsqKfConfig
from companion.core.waves.records import AxisModes, IdentifiedModes, ObservationWindow

_AR = ArConfig()


def _lsq(window: ObservationWindow, cfg: WavesConfig) -> IdentifiedModes:
    """lsq-kf's identification with its default table and [waves.ar]."""
    return identify_lsq(
        window, cfg, decimate_hz=LsqKfConfig().decimate_hz, ar_order=_AR.order, ar_dt_s=_AR.dt_s
    )


FREQS = np.array([0.083, 0.121, 0.19])
AMPS = np.array([0.30, 0.12, 0.05])
PHASES = np.array([0.3, 2.0, -1.2])


def _signal(t: np.ndarray) -> np.ndarray:
    return np.asarray(AMPS @ np.sin(2 * np.pi * np.outer(FREQS, t) + PHASES[:, None]))


def _window(t: np.ndarray, noise: float = 0.0, seed: int = 0) -> ObservationWindow:
    rng = np.random.default_rng(seed)
    y = _signal(t)
    vals = (
        np.stack([y + rng.normal(0, noise, t.size), 0.5 * y, 0.02 * y])
        if noise
        else np.stack([y, 0.5 * y, 0.02 * y])
    )
    return ObservationWindow(t_s=t, values=vals, noise=(noise, noise, noise))


def _uneven(duration_s: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1 / 30) + rng.normal(0, 0.004, round(duration_s * 30))
    return np.sort(t[rng.uniform(size=t.size) > 0.08])


def _match(ax: AxisModes, f: float) -> int:
    return int(np.argmin(np.abs(ax.freq_hz - f)))


def _check_modes(ax: AxisModes, t_ref: float, scale: float = 1.0) -> None:
    assert ax.n == FREQS.size, f"found {ax.n} modes at {ax.freq_hz}"
    for f, a, ph in zip(FREQS, AMPS, PHASES, strict=True):
        i = _match(ax, f)
        assert abs(ax.freq_hz[i] - f) < 0.005, f"freq {ax.freq_hz[i]:.4f} Hz vs {f} Hz"
        assert ax.amplitude[i] == pytest.approx(a * scale, rel=0.05), f"amp at {f} Hz"
        want = (2 * np.pi * f * t_ref + ph) % (2 * np.pi)
        err = math.remainder(float(ax.phase_rad[i]) - want, 2 * np.pi)
        assert abs(err) < 0.1, f"phase at {f} Hz off by {err:.3f} rad"


def test_lsq_recovers_clean_modes_on_uneven_noisy_samples() -> None:
    t = _uneven(90.0, 1)
    modes = _lsq(_window(t, noise=0.0115), WavesConfig())
    _check_modes(modes.axes[0], float(t[-1]))
    _check_modes(modes.axes[1], float(t[-1]), 0.5)
    # Tight, not just within the tolerance: least squares on real timestamps is near the CRLB.
    i = _match(modes.axes[0], FREQS[0])
    assert abs(modes.axes[0].freq_hz[i] - FREQS[0]) < 5e-4


def test_uneven_sampling_does_not_bias_lsq() -> None:
    cfg = WavesConfig()
    t_even = np.arange(0.0, 90.0, 1 / 30)
    even = _lsq(_window(t_even), cfg).axes[0]
    t_un = _uneven(90.0, 2)
    uneven = _lsq(_window(t_un), cfg).axes[0]
    for f in FREQS:
        i, j = _match(even, f), _match(uneven, f)
        assert abs(even.freq_hz[i] - uneven.freq_hz[j]) < 2e-4
        assert uneven.amplitude[j] == pytest.approx(even.amplitude[i], rel=0.01)


def test_lsq_separates_modes_closer_than_the_fft_resolution() -> None:
    """Two modes 0.01 Hz apart in a 60 s window (FFT resolution 0.0167 Hz) are both found."""
    t = _uneven(60.0, 3)
    y = 0.2 * np.sin(2 * np.pi * 0.15 * t) + 0.12 * np.sin(2 * np.pi * 0.16 * t + 1.0)
    w = ObservationWindow(t_s=t, values=np.stack([y, y, y]), noise=(0.0, 0.0, 0.0))
    ax = _lsq(w, WavesConfig()).axes[0]
    for f, a in ((0.15, 0.2), (0.16, 0.12)):
        i = _match(ax, f)
        assert abs(ax.freq_hz[i] - f) < 0.002, f"{ax.freq_hz} vs {f}"
        assert ax.amplitude[i] == pytest.approx(a, rel=0.05)


def test_paper_fft_recovers_bin_centred_modes_and_gates_small_ones() -> None:
    # 120 s at exactly 30 Hz: bins every 1/120 Hz; modes on bins are recovered exactly.
    t = np.arange(0.0, 120.0, 1 / 30)
    f = np.array([10, 20, 30]) / 120.0
    y = (
        0.3 * np.sin(2 * np.pi * f[0] * t + 0.4)
        + 0.1 * np.sin(2 * np.pi * f[1] * t)
        + 0.003 * np.sin(2 * np.pi * f[2] * t)
    )
    w = ObservationWindow(t_s=t, values=np.stack([y, y, y]), noise=(0.0, 0.0, 0.0))
    modes = identify_fft(w, WavesConfig())
    ax = modes.axes[0]
    assert modes.fft_accuracy_hz == pytest.approx(1 / 120.0)
    assert ax.n == 2, "the 1 % mode is under A_gate = 2 % of the largest (eq. 2)"
    np.testing.assert_allclose(np.sort(ax.freq_hz), f[:2], atol=1e-9)
    i = _match(ax, f[0])
    assert ax.amplitude[i] == pytest.approx(0.3, rel=1e-3)
    want = (2 * np.pi * f[0] * t[-1] + 0.4) % (2 * np.pi)
    assert abs(math.remainder(float(ax.phase_rad[i]) - want, 2 * np.pi)) < 1e-3
    assert modes.axes[2].n == 0, "the paper does not model heave"


def test_ar_fits_a_sinusoid_and_rejects_a_short_window() -> None:
    t = np.arange(0.0, 30.0, 1 / 30)
    modes = identify_ar(_window(t), WavesConfig(), order=_AR.order, dt_s=_AR.dt_s)
    assert modes.ar_coeffs is not None
    assert modes.ar_coeffs.shape == (3, _AR.order)
    short = _window(np.arange(0.0, 0.1, 1 / 30))
    with pytest.raises(WindowError, match="samples"):
        _lsq(short, WavesConfig())


def test_no_mode_below_the_windows_resolution_on_a_recorded_window() -> None:
    """An 18 s window of deck observations recorded by `zerotilt sim` (paper-gazebo seas, 7 m/s) on
    which the frequency refinement used to carry a roll mode to 0.0017 Hz with an 80 rad amplitude:
    every mode stays inside the band the window resolves, every tilt amplitude is physical."""
    data = np.load(Path(__file__).parent / "data" / "low_frequency_window.npz")
    t_s, values = data["t_s"], data["values"]
    cfg = WavesConfig()
    out = _lsq(ObservationWindow(t_s=t_s, values=values, noise=(0.02, 0.02, 0.05)), cfg)
    f_min = max(cfg.min_freq_hz, 0.5 / float(t_s[-1] - t_s[0]))
    for axis in out.axes:
        assert np.all(axis.freq_hz >= f_min), f"modes at {axis.freq_hz} Hz, band starts at {f_min:.4f} Hz"
    for axis in out.axes[:2]:
        assert axis.n >= 1
        assert np.all(axis.amplitude < 0.6), f"tilt amplitudes {axis.amplitude} rad"
