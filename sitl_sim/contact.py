"""Touchdown on the moving deck: detection geometry and the outcome's classification.

A touchdown is the first instant the landing gear (``gear_height_m`` below the centre of gravity,
along the deck normal) reaches a surface: the pad's deck plane when the drone is over the deck,
the home platform at z = 0, or the sea. Classification of a deck touchdown, in this order:
off the pad (lateral offset beyond the pad's half edge) -> MISSED; deck tilt above
``contact_max_tilt_rad`` or relative normal speed above ``contact_max_impact_m_s`` -> TIPPED;
relative speed along the deck above ``contact_max_slide_m_s`` -> SLID; otherwise LANDED.

A landing is judged on its first touchdown (:func:`landing_outcome`). A first touchdown the contact
model calls LANDED is a landing only if the drone still rests on a surface when the flight ends: a
drone that touched the pad gently and flew on (a crest met it while it waited, or the companion
climbed away without knowing it had touched) made an uncommanded contact, not a landing. That is
BOUNCED, and counted unsafe: a real vehicle bouncing off a heaving deck risks a rotor strike or a
rollover, and the deck tilt it touched at says nothing about a landing it never made.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from companion.config.sections.sim import SimConfig
from companion.core.frames import Vec3, rotation_ned_from_body
from sitl_sim.boat import PadPose

__all__ = [
    "BOUNCED",
    "ContactOutcome",
    "Surface",
    "Touchdown",
    "classify_touchdown",
    "gear_in_pad_frame",
    "landing_outcome",
]


class ContactOutcome(enum.Enum):
    LANDED = "landed"
    TIPPED = "tipped"
    SLID = "slid"
    MISSED = "missed"


BOUNCED = "bounced"
"""A landing's outcome when its first touchdown was gentle but the drone left the surface again."""


class Surface(enum.Enum):
    PAD = "pad"
    DECK = "deck"
    HOME = "home"
    SEA = "sea"


@dataclass(frozen=True, kw_only=True, slots=True)
class Touchdown:
    """One touchdown, as the truth recorded it. Speeds are relative to the deck."""

    t_s: float
    surface: Surface
    outcome: ContactOutcome
    deck_tilt_rad: float
    rel_normal_speed_m_s: float
    rel_lateral_speed_m_s: float
    lateral_offset_m: float
    offset_pad_xy_m: tuple[float, float]
    drone_tilt_rel_deck_rad: float


def gear_in_pad_frame(pos_ned_m: Vec3, pad: PadPose) -> tuple[float, float, float]:
    """The drone's centre of gravity in the pad frame (x bow, y starboard, z down into the deck).

    p_pad = R_ned_pad^T (p - p_pad), R = Rz(yaw) Ry(pitch) Rx(roll); scalar code, it runs every step.
    """
    cr, sr = math.cos(pad.roll_rad), math.sin(pad.roll_rad)
    cp, sp = math.cos(pad.pitch_rad), math.sin(pad.pitch_rad)
    cy, sy = math.cos(pad.yaw_rad), math.sin(pad.yaw_rad)
    dn = pos_ned_m[0] - pad.pos_ned_m[0]
    de = pos_ned_m[1] - pad.pos_ned_m[1]
    dd = pos_ned_m[2] - pad.pos_ned_m[2]
    # heading frame first, then undo pitch, then roll
    h1 = cy * dn + sy * de
    h2 = -sy * dn + cy * de
    x = cp * h1 - sp * dd
    z1 = sp * h1 + cp * dd
    y = cr * h2 + sr * z1
    z = -sr * h2 + cr * z1
    return x, y, z


def classify_touchdown(
    *,
    t_s: float,
    surface: Surface,
    drone_pos_ned_m: Vec3,
    drone_vel_ned_m_s: Vec3,
    drone_rpy_rad: Vec3,
    pad: PadPose,
    cfg: SimConfig,
    pad_size_m: float,
) -> Touchdown:
    """The outcome of a touchdown at ``t_s`` given the drone's and the pad's states at that instant."""
    r_pad = rotation_ned_from_body(pad.roll_rad, pad.pitch_rad, pad.yaw_rad)
    dv = np.array(drone_vel_ned_m_s) - np.array(pad.vel_ned_m_s)
    v_pad = r_pad.T @ dv
    x, y, _ = gear_in_pad_frame(drone_pos_ned_m, pad)
    normal_speed = float(v_pad[2])
    lateral_speed = float(math.hypot(v_pad[0], v_pad[1]))
    r_body = rotation_ned_from_body(*drone_rpy_rad)
    rel = float(np.clip((r_body[:, 2] @ r_pad[:, 2]), -1.0, 1.0))
    drone_rel_tilt = math.acos(rel)
    tilt = pad.tilt_rad
    offset = math.hypot(x, y)
    half = 0.5 * pad_size_m
    if surface == Surface.SEA:
        outcome = ContactOutcome.MISSED
    elif surface == Surface.HOME:
        outcome = (
            ContactOutcome.TIPPED if normal_speed > cfg.contact_max_impact_m_s else ContactOutcome.LANDED
        )
    elif abs(x) > half or abs(y) > half:
        outcome = ContactOutcome.MISSED
    elif tilt > cfg.contact_max_tilt_rad or normal_speed > cfg.contact_max_impact_m_s:
        outcome = ContactOutcome.TIPPED
    elif lateral_speed > cfg.contact_max_slide_m_s:
        outcome = ContactOutcome.SLID
    else:
        outcome = ContactOutcome.LANDED
    return Touchdown(
        t_s=t_s,
        surface=surface,
        outcome=outcome,
        deck_tilt_rad=tilt if surface in (Surface.PAD, Surface.DECK) else 0.0,
        rel_normal_speed_m_s=normal_speed,
        rel_lateral_speed_m_s=lateral_speed,
        lateral_offset_m=offset,
        offset_pad_xy_m=(x, y),
        drone_tilt_rel_deck_rad=drone_rel_tilt,
    )


def landing_outcome(first_surface: str, first_outcome: str, resting_on: str | None) -> str:
    """A landing's outcome from its first touchdown (``Surface`` and ``ContactOutcome`` values) and
    the surface the drone rests on when the flight ends (None: airborne): "missed" off the pad,
    "bounced" for a gentle touchdown it flew on from, else the contact model's outcome."""
    if first_surface != Surface.PAD.value:
        return ContactOutcome.MISSED.value
    if first_outcome == ContactOutcome.LANDED.value and resting_on is None:
        return BOUNCED
    return first_outcome
