"""The ship air-wake: where it slows the wind, where it blows down and up, how it follows the relative
wind, and that switching it off leaves the world as it was."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from companion.config.model import Config
from sitl_sim.airwake import AirWake
from sitl_sim.lockstep import LockstepSim

SIM = dataclasses.replace(Config().sim, airwake=True)
PAD = (0.0, 0.0, 0.0)
NORTH_WIND = (-12.0, 0.0, 0.0)  # from the bow of a boat heading north, blowing aft


def _at(fwd_m: float, height_m: float, wind: tuple[float, float, float] = NORTH_WIND, stbd_m: float = 0.0):  # type: ignore[no-untyped-def]
    return AirWake(SIM, seed=1).mean_field((fwd_m, stbd_m, -height_m), PAD, 0.0, wind)


def test_a_headwind_is_slowed_below_the_roof_behind_the_superstructure_and_not_above_it() -> None:
    face = SIM.airwake_distance_m
    (dn, _, _), _ = _at(face - 1.0, 0.5)
    assert dn > 0.4 * 12.0  # most of the 12 m/s southward wind gone just behind the face
    (dn_high, _, dd_high), sigma_high = _at(face - 1.0, 3.0 * SIM.airwake_height_m)
    assert abs(dn_high) < 0.05
    assert abs(dd_high) < 0.05
    assert sigma_high < 0.05
    (dn_front, _, _), _ = _at(face + 1.0, 0.5)  # forward of the face: over the superstructure
    assert dn_front == 0.0


def test_updraft_at_the_face_downdraft_at_reattachment_and_turbulence_in_the_shear_layer() -> None:
    face, h = SIM.airwake_distance_m, SIM.airwake_height_m
    l_r = SIM.airwake_reattach_heights * h
    (_, _, d_face), _ = _at(face - 0.1, 0.5 * h)
    (_, _, d_reattach), _ = _at(face - l_r, 0.3)
    assert d_face < -0.5  # NED down < 0: rising air
    assert d_reattach > 1.0
    x = 0.5 * l_r
    z_shear = h * (1.0 - x / l_r)
    _, in_layer = _at(face - x, z_shear)
    _, under = _at(face - x, 0.05)
    assert in_layer > 2.0 * under
    assert math.isclose(in_layer, SIM.airwake_turbulence * 12.0, rel_tol=0.02)


def test_the_wake_follows_the_relative_wind() -> None:
    face = SIM.airwake_distance_m
    (from_astern, _, _), _ = _at(face - 1.0, 0.5, wind=(12.0, 0.0, 0.0))
    assert from_astern == 0.0
    # 45 deg off the starboard bow: weaker, and carried to port
    w45 = (-12.0 / math.sqrt(2.0), -12.0 / math.sqrt(2.0), 0.0)
    port = _at(face - 3.0, 0.5, wind=w45, stbd_m=-3.0)[0]
    stbd = _at(face - 3.0, 0.5, wind=w45, stbd_m=3.0)[0]
    assert math.hypot(port[0], port[1]) > 3.0 * math.hypot(stbd[0], stbd[1])
    head = _at(face - 3.0, 0.5)[0]
    assert math.hypot(port[0], port[1]) < math.hypot(head[0], head[1])


def test_shear_layer_turbulence_has_the_stated_std() -> None:
    wake = AirWake(SIM, seed=3)
    face, h = SIM.airwake_distance_m, SIM.airwake_height_m
    x = 0.5 * SIM.airwake_reattach_heights * h
    pos = (face - x, 0.0, -h * 0.5)
    (mn, _, _), sigma = wake.mean_field(pos, PAD, 0.0, NORTH_WIND)
    samples = np.array([wake.step(0.01, pos, PAD, 0.0, NORTH_WIND)[0] - mn for _ in range(20000)])
    assert abs(samples.std() / sigma - 1.0) < 0.15


def test_off_by_default_and_on_it_changes_the_flight() -> None:
    base = dataclasses.replace(
        Config().sim, wind_mean_m_s=12.0, camera_mode="off", start_alt_m=0.6, boat_pos_ned_m=(0.0, 0.0, 0.0)
    )
    assert not base.airwake
    runs = {}
    for on in (False, True):
        sim = LockstepSim(dataclasses.replace(Config(), sim=dataclasses.replace(base, airwake=on)))
        assert (sim.world.airwake is not None) is on
        sim.run_for(3.0)
        runs[on] = (sim.world.drone.n_m, sim.world.drone.d_m)
    assert runs[True] != runs[False]
