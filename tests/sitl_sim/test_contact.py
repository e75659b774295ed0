"""Touchdown on the deck: level, tilted, hard and off-pad landings are classified as a user expects."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.core.records import VelocitySetpoint
from sitl_sim.autopilot import CommandResult, LandedState, Px4Mode
from sitl_sim.contact import BOUNCED, ContactOutcome, Surface, landing_outcome
from sitl_sim.lockstep import LockstepSim


class Deck:
    """Test double of a scenario: constant roll/pitch, heave z = amp sin(2 pi f t)."""

    def __init__(
        self, roll_rad: float = 0.0, pitch_rad: float = 0.0, heave_m: float = 0.0, f_hz: float = 0.1
    ):
        self.roll, self.pitch, self.heave, self.f = roll_rad, pitch_rad, heave_m, f_hz

    def sample(
        self, t_s: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        t = np.asarray(t_s, dtype=np.float64)
        z = self.heave * np.sin(2 * np.pi * self.f * t)
        return np.full_like(t, self.roll), np.full_like(t, self.pitch), z


def cfg_with(**sim: object) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "wind_mean_m_s": 0.0,
            "camera_mode": "off",
            "boat_drift_std_m": 0.0,
            "boat_yaw_drift_std_rad": 0.0,
            **sim,
        }
    )
    return config_from_mapping(data)


def land_at(sim: LockstepSim, offset_ned_m: tuple[float, float], descent_m_s: float) -> None:
    """Hover 3 m over pad centre + offset, then descend at ``descent_m_s`` until a touchdown."""
    assert sim.arm() == CommandResult.ACCEPTED
    sim.takeoff(alt_m=3.0)
    sim.run_for(5.0)
    sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0, 0, 0), yaw_rate_rad_s=0.0))
    assert sim.set_mode(Px4Mode.OFFBOARD) == CommandResult.ACCEPTED
    descending = False
    while not sim.truth().touchdowns:
        if sim.t_s > 120.0:
            raise AssertionError(f"no touchdown by t={sim.t_s:.0f} s, at {sim.uav_state().pos_ned_m}")
        s = sim.uav_state()
        pad = sim.truth().pad.pos_ned_m
        en = pad[0] + offset_ned_m[0] - s.pos_ned_m[0]
        ee = pad[1] + offset_ned_m[1] - s.pos_ned_m[1]
        if math.hypot(en, ee) < 0.05 and math.hypot(*s.vel_ned_m_s[:2]) < 0.1:
            descending = True
        vd = descent_m_s if descending else 0.0
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(en, ee, vd), yaw_rate_rad_s=0.0))
        sim.step(0.02)


def test_level_touchdown_lands_reports_landed_and_accepts_disarm() -> None:
    deck = Deck(heave_m=0.3)
    sim = LockstepSim(cfg_with(), deck=deck)
    land_at(sim, (0.0, 0.0), 0.5)
    td = sim.truth().touchdowns[0]
    assert td.surface == Surface.PAD
    assert td.outcome == ContactOutcome.LANDED
    assert td.lateral_offset_m < 0.1
    assert td.deck_tilt_rad == pytest.approx(0.0, abs=1e-9)
    heave_rate = 0.3 * 2 * math.pi * 0.1 * math.cos(2 * math.pi * 0.1 * td.t_s)
    assert td.rel_normal_speed_m_s == pytest.approx(0.5 - heave_rate, abs=0.12)
    for _ in range(40):
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0, 0, 0.3), yaw_rate_rad_s=0.0))
        sim.step(0.05)
    assert sim.landed_state == LandedState.ON_GROUND
    assert sim.disarm() == CommandResult.ACCEPTED
    # the drone rides the heaving deck
    sim.run_for(2.5)
    pad_z = sim.truth().pad.pos_ned_m[2]
    assert sim.uav_state().pos_ned_m[2] == pytest.approx(pad_z - sim.cfg.sim.gear_height_m, abs=1e-6)
    assert len(sim.truth().touchdowns) == 1


def test_a_gentle_touchdown_the_drone_climbs_away_from_is_bounced_not_landed() -> None:
    sim = LockstepSim(cfg_with(), deck=Deck(heave_m=0.3))
    land_at(sim, (0.0, 0.0), 0.5)
    td = sim.truth().touchdowns[0]
    assert td.outcome == ContactOutcome.LANDED
    assert sim.truth().attached == "pad"
    for _ in range(40):  # the companion, not knowing it touched, climbs back
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0, 0, -1.0), yaw_rate_rad_s=0.0))
        sim.step(0.05)
    assert sim.truth().attached is None
    assert landing_outcome(td.surface.value, td.outcome.value, sim.truth().attached) == BOUNCED
    assert landing_outcome(td.surface.value, td.outcome.value, "pad") == "landed"


def test_the_landing_outcome_is_the_first_touchdowns_unless_it_bounced() -> None:
    assert landing_outcome("pad", "tipped", None) == "tipped"  # a hard contact stays unsafe as it was
    assert landing_outcome("pad", "slid", "pad") == "slid"
    assert landing_outcome("deck", "landed", "deck") == "missed"
    assert landing_outcome("sea", "missed", None) == "missed"
    assert landing_outcome("pad", "landed", "deck") == "landed"  # it slid off later: judged on the first


def test_touchdown_on_a_deck_tilted_beyond_the_limit_tips() -> None:
    sim = LockstepSim(cfg_with(), deck=Deck(roll_rad=0.45))
    land_at(sim, (0.0, 0.0), 0.5)
    td = sim.truth().touchdowns[0]
    assert td.outcome == ContactOutcome.TIPPED
    assert td.deck_tilt_rad == pytest.approx(0.45, abs=1e-6)
    # within the limit the same approach lands
    sim = LockstepSim(cfg_with(), deck=Deck(roll_rad=0.2))
    land_at(sim, (0.0, 0.0), 0.5)
    assert sim.truth().touchdowns[0].outcome == ContactOutcome.LANDED


def test_hard_touchdown_tips() -> None:
    sim = LockstepSim(cfg_with(contact_max_impact_m_s=1.0), deck=Deck())
    land_at(sim, (0.0, 0.0), 1.5)
    td = sim.truth().touchdowns[0]
    assert td.rel_normal_speed_m_s > 1.0
    assert td.outcome == ContactOutcome.TIPPED


def test_touchdown_off_the_pad_misses() -> None:
    sim = LockstepSim(cfg_with(), deck=Deck())
    land_at(sim, (1.6, 0.0), 0.5)
    td = sim.truth().touchdowns[0]
    assert td.surface == Surface.DECK
    assert td.outcome == ContactOutcome.MISSED
    assert td.offset_pad_xy_m[0] == pytest.approx(1.6, abs=0.1)


def test_landing_in_the_sea_misses() -> None:
    sim = LockstepSim(cfg_with(), deck=Deck())
    land_at(sim, (-4.0, 12.0), 1.0)
    td = sim.truth().touchdowns[0]
    assert td.surface == Surface.SEA
    assert td.outcome == ContactOutcome.MISSED


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-3.0, 3.0),
    y=st.floats(-3.0, 3.0),
    roll=st.floats(-0.6, 0.6),
    pitch=st.floats(-0.6, 0.6),
    vd=st.floats(0.0, 3.0),
    vn=st.floats(-2.0, 2.0),
)
@example(x=0.0, y=-1.0, roll=-0.509388527006819, pitch=0.0, vd=0.0, vn=0.0)  # on the pad's edge
def test_classification_follows_the_documented_order(
    x: float, y: float, roll: float, pitch: float, vd: float, vn: float
) -> None:
    from sitl_sim.boat import PadPose
    from sitl_sim.contact import classify_touchdown

    cfg = cfg_with().sim
    pad = PadPose(
        t_s=0.0,
        pos_ned_m=(0.0, 0.0, 0.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=0.0,
    )
    from companion.core.frames import rotation_ned_from_body

    r = rotation_ned_from_body(roll, pitch, 0.0)
    pos = tuple(float(v) for v in r @ np.array([x, y, -cfg.gear_height_m]))
    td = classify_touchdown(
        t_s=0.0,
        surface=Surface.PAD,
        drone_pos_ned_m=pos,  # type: ignore[arg-type]
        drone_vel_ned_m_s=(vn, 0.0, vd),
        drone_rpy_rad=(roll, pitch, 0.0),
        pad=pad,
        cfg=cfg,
        pad_size_m=2.0,
    )
    assert td.offset_pad_xy_m == pytest.approx((x, y), abs=1e-9)
    # the pad's edge is decided on the offset the classifier measured (x, y to 1e-9): a point generated
    # exactly on the edge (|y| = 1.0) lands 2e-16 either side of it after the rotation
    off_x, off_y = td.offset_pad_xy_m
    if abs(off_x) > 1.0 or abs(off_y) > 1.0:
        assert td.outcome == ContactOutcome.MISSED
    elif td.deck_tilt_rad > cfg.contact_max_tilt_rad or td.rel_normal_speed_m_s > cfg.contact_max_impact_m_s:
        assert td.outcome == ContactOutcome.TIPPED
    elif td.rel_lateral_speed_m_s > cfg.contact_max_slide_m_s:
        assert td.outcome == ContactOutcome.SLID
    else:
        assert td.outcome == ContactOutcome.LANDED
    assert td.deck_tilt_rad == pytest.approx(math.acos(math.cos(roll) * math.cos(pitch)), abs=1e-9)
    assert td.drone_tilt_rel_deck_rad == pytest.approx(0.0, abs=1e-6)
