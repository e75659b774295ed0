"""Topics, message definitions and the conversion between our records and ROS 2 messages.

Frames at this boundary: our world frame is NED and bodies are FRD (:mod:`companion.core.frames`);
ROS (REP 103/105) uses ENU world frames and FLU bodies. Standard-type topics (the ones Foxglove,
PlotJuggler and ``ros2 bag`` show) are converted to ENU/FLU here, with ``frame_id`` "map" (ENU) or
"camera_optical". The project's own ``zerotilt_msgs`` topics keep our NED records bit for bit (the
float64 ``t_s`` field is the process clock) and are what :mod:`companion.replay` reads.

Topics (all stamps: ``round(t_s * 1e9) + epoch_offset_ns``):

======================================  ==========================================  ==================
topic                                   type                                        frame
======================================  ==========================================  ==================
/zerotilt/run_info                      zerotilt_msgs/msg/RunInfo (once, first)     -
/zerotilt/deck/observation              zerotilt_msgs/msg/DeckObservation           NED
/zerotilt/deck/prediction               zerotilt_msgs/msg/DeckPrediction            NED (z down)
/zerotilt/deck/modes                    zerotilt_msgs/msg/IdentifiedModes           -
/zerotilt/deck/identify_start           zerotilt_msgs/msg/IdentificationStarted     -
/zerotilt/uav/state                     zerotilt_msgs/msg/UavState                  NED / FRD
/zerotilt/setpoint                      zerotilt_msgs/msg/VelocitySetpoint          NED
/zerotilt/pad_pose                      zerotilt_msgs/msg/PadPoseInCamera           OpenCV camera
/zerotilt/mpc/solution                  zerotilt_msgs/msg/MpcSolution               NED
/zerotilt/mission/transition            zerotilt_msgs/msg/MissionTransition         -
/zerotilt/core/start                    zerotilt_msgs/msg/CoreStart (once)          -
/zerotilt/core/frame                    zerotilt_msgs/msg/FrameEvent                -
/zerotilt/control/tick                  zerotilt_msgs/msg/ControlTick               NED / FRD
/deck/pose                              geometry_msgs/msg/PoseStamped               ENU ("map") / FLU
/uav/pose                               geometry_msgs/msg/PoseStamped               ENU ("map") / FLU
/setpoint/velocity                      geometry_msgs/msg/TwistStamped              ENU ("map")
/camera/image/compressed                sensor_msgs/msg/CompressedImage (JPEG)      camera_optical
/diagnostics                            diagnostic_msgs/msg/DiagnosticArray         -
======================================  ==========================================  ==================

The last three carry what :func:`companion.core.pipeline.tick` needs (the vehicle status, the
frame arrivals, the snapshot's event counts, the reported compute time), so replay re-runs the
mission and the controller on exactly the recorded inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from companion.core.frames import Vec3, enu_from_ned, rotation_ned_from_body
from companion.core.mission.records import Landed, MissionCommand, ModeRequest, Reference
from companion.core.pipeline import VehicleStatus
from companion.core.records import (
    DeckObservation,
    DeckPrediction,
    PadPoseInCamera,
    UavState,
    VelocitySetpoint,
)
from companion.io.flight_log.records import (
    HEALTH_LEVELS,
    CameraFrame,
    ControlTick,
    CoreStart,
    FrameEvent,
    HealthReport,
    Identification,
    IdentificationStarted,
    LogRecord,
    MissionTransition,
    ModeEstimate,
    MpcSolution,
    PredictionRecord,
    RunInfo,
)

__all__ = [
    "TOPIC_TYPES",
    "Topic",
    "build_typestore",
    "decode",
    "encode",
    "euler_ned_frd_from_quat_enu_flu",
    "quat_enu_flu_from_euler_ned_frd",
]


class Topic:
    """Topic names (see the module docstring for types and frames)."""

    RUN_INFO = "/zerotilt/run_info"
    DECK_OBSERVATION = "/zerotilt/deck/observation"
    DECK_PREDICTION = "/zerotilt/deck/prediction"
    DECK_MODES = "/zerotilt/deck/modes"
    DECK_IDENTIFY_START = "/zerotilt/deck/identify_start"
    UAV_STATE = "/zerotilt/uav/state"
    SETPOINT = "/zerotilt/setpoint"
    PAD_POSE = "/zerotilt/pad_pose"
    MPC_SOLUTION = "/zerotilt/mpc/solution"
    MISSION_TRANSITION = "/zerotilt/mission/transition"
    CORE_START = "/zerotilt/core/start"
    FRAME_EVENT = "/zerotilt/core/frame"
    CONTROL_TICK = "/zerotilt/control/tick"
    DECK_POSE = "/deck/pose"
    UAV_POSE = "/uav/pose"
    SETPOINT_VELOCITY = "/setpoint/velocity"
    CAMERA_IMAGE = "/camera/image/compressed"
    DIAGNOSTICS = "/diagnostics"


_PKG = "zerotilt_msgs/msg/"

# The project's own message definitions (ROS 2 .msg syntax), registered in the typestore.
_OWN_MSGS: dict[str, str] = {
    "RunInfo": """
std_msgs/Header header
string software_version
string config_toml
string command
int64 epoch_offset_ns
""",
    "DeckObservation": """
std_msgs/Header header
float64 t_s
float64[3] pos_ned_m
float64 roll_rad
float64 pitch_rad
float64 yaw_rad
float64 tilt_noise_rad
float64 pos_noise_m
""",
    "DeckPrediction": """
std_msgs/Header header
float64 t_s
int64 n_observations
int64 n_identifications
string method
float64 t0_s
float64 dt_s
float64[] roll_rad
float64[] pitch_rad
float64[] z_ned_m
""",
    "IdentificationStarted": """
std_msgs/Header header
float64 t_s
string method
int64 n_observations
""",
    "IdentifiedModes": """
std_msgs/Header header
float64 t_s
float64 t_started_s
int64 n_observations
string method
float64 accuracy
string[] axis
float64[] frequency_hz
float64[] amplitude
float64[] phase_rad
""",
    "UavState": """
std_msgs/Header header
float64 t_s
float64[3] pos_ned_m
float64[3] vel_ned_m_s
float64[3] acc_ned_m_s2
float64 roll_rad
float64 pitch_rad
float64 yaw_rad
float64 yaw_rate_rad_s
""",
    "VelocitySetpoint": """
std_msgs/Header header
float64 t_s
float64[3] vel_ned_m_s
float64 yaw_rate_rad_s
bool hold
""",
    "PadPoseInCamera": """
std_msgs/Header header
float64 t_s
float64[3] t_cam_pad_m
float64[3] rvec_cam_pad
int32 n_tags
float64 reproj_err_px
""",
    "MpcSolution": """
std_msgs/Header header
float64 t_s
float64 solve_time_s
float64 cost
int32 iterations
string status
bool j2_enabled
float64[3] vel_cmd_ned_m_s
float64 yaw_rate_cmd_rad_s
float64 plan_dt_s
float64[] plan_z_ned_m
""",
    "MissionTransition": """
std_msgs/Header header
float64 t_s
string from_state
string to_state
string reason
""",
    "CoreStart": """
std_msgs/Header header
float64 t_s
string method
string waves_method
int64 seed
int64 prediction_n
string code_digest
""",
    "FrameEvent": """
std_msgs/Header header
float64 t_s
float64 t_capture_s
string event
string reason
""",
    # vehicle status (ages may be +inf: never), snapshot counts, command and setpoint, compute time
    "ControlTick": """
std_msgs/Header header
float64 t_s
bool has_uav
float64 uav_t_s
float64[3] uav_pos_ned_m
float64[3] uav_vel_ned_m_s
float64[3] uav_acc_ned_m_s2
float64 uav_roll_rad
float64 uav_pitch_rad
float64 uav_yaw_rad
float64 uav_yaw_rate_rad_s
float64 heartbeat_age_s
float64 telemetry_age_s
bool armed
bool offboard
string landed
bool has_battery
float64 battery_frac
int64 n_frames
int64 n_observations
int64 n_ident_started
int64 n_ident_applied
bool has_command
string reference
bool stream
string want_mode
int8 want_armed
bool j2_enabled
float64 height_above_pad_m
float64 climb_rate_m_s
float64 descent_rate_m_s
bool keep_station
bool has_setpoint
float64 setpoint_t_s
float64[3] setpoint_vel_ned_m_s
float64 setpoint_yaw_rate_rad_s
bool setpoint_hold
string prediction_source
string hold_reason
float64 compute_s
float64 wall_s
float64 cpu_s
string error
""",
}

TOPIC_TYPES: dict[str, str] = {
    Topic.RUN_INFO: _PKG + "RunInfo",
    Topic.DECK_OBSERVATION: _PKG + "DeckObservation",
    Topic.DECK_PREDICTION: _PKG + "DeckPrediction",
    Topic.DECK_MODES: _PKG + "IdentifiedModes",
    Topic.DECK_IDENTIFY_START: _PKG + "IdentificationStarted",
    Topic.UAV_STATE: _PKG + "UavState",
    Topic.SETPOINT: _PKG + "VelocitySetpoint",
    Topic.PAD_POSE: _PKG + "PadPoseInCamera",
    Topic.MPC_SOLUTION: _PKG + "MpcSolution",
    Topic.MISSION_TRANSITION: _PKG + "MissionTransition",
    Topic.CORE_START: _PKG + "CoreStart",
    Topic.FRAME_EVENT: _PKG + "FrameEvent",
    Topic.CONTROL_TICK: _PKG + "ControlTick",
    Topic.DECK_POSE: "geometry_msgs/msg/PoseStamped",
    Topic.UAV_POSE: "geometry_msgs/msg/PoseStamped",
    Topic.SETPOINT_VELOCITY: "geometry_msgs/msg/TwistStamped",
    Topic.CAMERA_IMAGE: "sensor_msgs/msg/CompressedImage",
    Topic.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

FRAME_ENU = "map"
FRAME_CAMERA = "camera_optical"

# NED <-> ENU world axes and FRD <-> FLU body axes (both involutions).
_P_WORLD = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_P_BODY = np.diag([1.0, -1.0, -1.0])


def build_typestore() -> Typestore:
    """ROS 2 Humble's standard types plus ``zerotilt_msgs`` (a new store each call: no shared state)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in _OWN_MSGS.items():
        types.update(get_types_from_msg(text.strip() + "\n", _PKG + name))
    store.register(types)
    return store


def stamp_ns(t_s: float, epoch_offset_ns: int) -> int:
    """The log timestamp of process time ``t_s``."""
    return round(t_s * 1e9) + epoch_offset_ns


def t_from_stamp_ns(ns: int, epoch_offset_ns: int) -> float:
    """Process time of a log timestamp (inverse of :func:`stamp_ns` to within 0.5 ns)."""
    return (ns - epoch_offset_ns) / 1e9


def quat_enu_flu_from_euler_ned_frd(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, ...]:
    """(x, y, z, w) of R_enu_flu = P_world R_ned_frd(roll, pitch, yaw) P_body (Z-Y-X Euler, NED/FRD)."""
    R = _P_WORLD @ rotation_ned_from_body(roll_rad, pitch_rad, yaw_rad) @ _P_BODY
    return _quat_from_matrix(R)


def euler_ned_frd_from_quat_enu_flu(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in NED/FRD of an ENU/FLU orientation quaternion (need not be unit length)."""
    R_enu = _matrix_from_quat(x, y, z, w)
    R = _P_WORLD @ R_enu @ _P_BODY
    pitch = -math.asin(max(-1.0, min(1.0, float(R[2, 0]))))
    roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    return roll, pitch, yaw


def _quat_from_matrix(R: npt.NDArray[np.float64]) -> tuple[float, ...]:
    # Shepperd's method: pick the largest of (w, x, y, z) to divide by.
    tr = float(np.trace(R))
    cands = (tr, float(R[0, 0]), float(R[1, 1]), float(R[2, 2]))
    i = int(np.argmax(cands))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return (float(x), float(y), float(z), float(w))


def _matrix_from_quat(x: float, y: float, z: float, w: float) -> npt.NDArray[np.float64]:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f"orientation quaternion must be finite and non-zero, got {(x, y, z, w)!r}")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class _Codec:
    """Builds and reads messages of one typestore."""

    def __init__(self, store: Typestore, epoch_offset_ns: int) -> None:
        self.store = store
        self.epoch_offset_ns = epoch_offset_ns
        t = store.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Header = t["std_msgs/msg/Header"]

    def header(self, t_s: float, frame_id: str = "") -> Any:
        ns = stamp_ns(t_s, self.epoch_offset_ns)
        return self.Header(
            stamp=self.Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame_id
        )

    def msg(self, typename: str, **fields: Any) -> Any:
        return self.store.types[typename](**fields)

    def pose_stamped(self, t_s: float, pos_ned_m: Vec3, roll: float, pitch: float, yaw: float) -> Any:
        t = self.store.types
        px, py, pz = enu_from_ned(pos_ned_m)
        qx, qy, qz, qw = quat_enu_flu_from_euler_ned_frd(roll, pitch, yaw)
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=px, y=py, z=pz),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        return t["geometry_msgs/msg/PoseStamped"](header=self.header(t_s, FRAME_ENU), pose=pose)


def _arr(values: Any) -> npt.NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64)


def _vec3(values: Any) -> Vec3:
    a = np.asarray(values, dtype=np.float64)
    return (float(a[0]), float(a[1]), float(a[2]))


Encoded = list[tuple[str, Any]]


def _count(n: int | None) -> int:
    """An optional count on the wire: -1 for unknown."""
    return -1 if n is None else int(n)


def _uncount(n: Any) -> int | None:
    return None if int(n) < 0 else int(n)


def encode(codec: _Codec, record: LogRecord) -> Encoded:
    """(topic, message) pairs for ``record``: its exact zerotilt_msgs form and any standard view."""
    handler = _ENCODERS.get(type(record))
    if handler is None:
        raise TypeError(f"no flight-log topic for records of type {type(record).__name__}")
    return handler(codec, record)


def _enc_deck(c: _Codec, r: Any) -> Encoded:
    obs: DeckObservation = r
    own = c.msg(
        _PKG + "DeckObservation",
        header=c.header(obs.t_s, "ned"),
        t_s=obs.t_s,
        pos_ned_m=_arr(obs.pos_ned_m),
        roll_rad=obs.roll_rad,
        pitch_rad=obs.pitch_rad,
        yaw_rad=obs.yaw_rad,
        tilt_noise_rad=obs.tilt_noise_rad,
        pos_noise_m=obs.pos_noise_m,
    )
    view = c.pose_stamped(obs.t_s, obs.pos_ned_m, obs.roll_rad, obs.pitch_rad, obs.yaw_rad)
    return [(Topic.DECK_OBSERVATION, own), (Topic.DECK_POSE, view)]


def _enc_uav(c: _Codec, r: Any) -> Encoded:
    s: UavState = r
    own = c.msg(
        _PKG + "UavState",
        header=c.header(s.t_s, "ned"),
        t_s=s.t_s,
        pos_ned_m=_arr(s.pos_ned_m),
        vel_ned_m_s=_arr(s.vel_ned_m_s),
        acc_ned_m_s2=_arr(s.acc_ned_m_s2),
        roll_rad=s.roll_rad,
        pitch_rad=s.pitch_rad,
        yaw_rad=s.yaw_rad,
        yaw_rate_rad_s=s.yaw_rate_rad_s,
    )
    view = c.pose_stamped(s.t_s, s.pos_ned_m, s.roll_rad, s.pitch_rad, s.yaw_rad)
    return [(Topic.UAV_STATE, own), (Topic.UAV_POSE, view)]


def _enc_setpoint(c: _Codec, r: Any) -> Encoded:
    sp: VelocitySetpoint = r
    t = c.store.types
    own = c.msg(
        _PKG + "VelocitySetpoint",
        header=c.header(sp.t_s, "ned"),
        t_s=sp.t_s,
        vel_ned_m_s=_arr(sp.vel_ned_m_s),
        yaw_rate_rad_s=sp.yaw_rate_rad_s,
        hold=sp.hold,
    )
    vx, vy, vz = enu_from_ned(sp.vel_ned_m_s)
    twist = t["geometry_msgs/msg/Twist"](
        linear=t["geometry_msgs/msg/Vector3"](x=vx, y=vy, z=vz),
        # yaw rate about down (NED) is minus the rate about up (ENU)
        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=-sp.yaw_rate_rad_s),
    )
    view = t["geometry_msgs/msg/TwistStamped"](header=c.header(sp.t_s, FRAME_ENU), twist=twist)
    return [(Topic.SETPOINT, own), (Topic.SETPOINT_VELOCITY, view)]


def _enc_pad(c: _Codec, r: Any) -> Encoded:
    p: PadPoseInCamera = r
    own = c.msg(
        _PKG + "PadPoseInCamera",
        header=c.header(p.t_s, FRAME_CAMERA),
        t_s=p.t_s,
        t_cam_pad_m=_arr(p.t_cam_pad_m),
        rvec_cam_pad=_arr(p.rvec_cam_pad),
        n_tags=p.n_tags,
        reproj_err_px=p.reproj_err_px,
    )
    return [(Topic.PAD_POSE, own)]


def _enc_prediction(c: _Codec, r: Any) -> Encoded:
    rec: PredictionRecord = r
    p = rec.prediction
    own = c.msg(
        _PKG + "DeckPrediction",
        header=c.header(rec.t_s, "ned"),
        t_s=rec.t_s,
        n_observations=_count(rec.n_observations),
        n_identifications=_count(rec.n_identifications),
        method=rec.method,
        t0_s=p.t0_s,
        dt_s=p.dt_s,
        roll_rad=_arr(p.roll_rad),
        pitch_rad=_arr(p.pitch_rad),
        z_ned_m=_arr(p.z_ned_m),
    )
    return [(Topic.DECK_PREDICTION, own)]


def _enc_modes(c: _Codec, r: Any) -> Encoded:
    rec: Identification = r
    own = c.msg(
        _PKG + "IdentifiedModes",
        header=c.header(rec.t_s),
        t_s=rec.t_s,
        t_started_s=rec.t_s if rec.t_started_s is None else rec.t_started_s,
        n_observations=_count(rec.n_observations),
        method=rec.method,
        accuracy=rec.accuracy,
        axis=[m.axis for m in rec.modes],
        frequency_hz=_arr([m.frequency_hz for m in rec.modes]),
        amplitude=_arr([m.amplitude for m in rec.modes]),
        phase_rad=_arr([m.phase_rad for m in rec.modes]),
    )
    return [(Topic.DECK_MODES, own)]


def _enc_identify_start(c: _Codec, r: Any) -> Encoded:
    rec: IdentificationStarted = r
    own = c.msg(
        _PKG + "IdentificationStarted",
        header=c.header(rec.t_s),
        t_s=rec.t_s,
        method=rec.method,
        n_observations=_count(rec.n_observations),
    )
    return [(Topic.DECK_IDENTIFY_START, own)]


def _enc_mpc(c: _Codec, r: Any) -> Encoded:
    m: MpcSolution = r
    own = c.msg(
        _PKG + "MpcSolution",
        header=c.header(m.t_s, "ned"),
        t_s=m.t_s,
        solve_time_s=m.solve_time_s,
        cost=m.cost,
        iterations=m.iterations,
        status=m.status,
        j2_enabled=m.j2_enabled,
        vel_cmd_ned_m_s=_arr(m.vel_cmd_ned_m_s),
        yaw_rate_cmd_rad_s=m.yaw_rate_cmd_rad_s,
        plan_dt_s=m.plan_dt_s,
        plan_z_ned_m=_arr(m.plan_z_ned_m),
    )
    return [(Topic.MPC_SOLUTION, own)]


def _enc_transition(c: _Codec, r: Any) -> Encoded:
    m: MissionTransition = r
    own = c.msg(
        _PKG + "MissionTransition",
        header=c.header(m.t_s),
        t_s=m.t_s,
        from_state=m.from_state,
        to_state=m.to_state,
        reason=m.reason,
    )
    return [(Topic.MISSION_TRANSITION, own)]


def _enc_core_start(c: _Codec, r: Any) -> Encoded:
    m: CoreStart = r
    own = c.msg(
        _PKG + "CoreStart",
        header=c.header(m.t_s),
        t_s=m.t_s,
        method=m.method,
        waves_method=m.waves_method,
        seed=m.seed,
        prediction_n=m.prediction_n,
        code_digest=m.code_digest,
    )
    return [(Topic.CORE_START, own)]


def _enc_frame_event(c: _Codec, r: Any) -> Encoded:
    m: FrameEvent = r
    own = c.msg(
        _PKG + "FrameEvent",
        header=c.header(m.t_s),
        t_s=m.t_s,
        t_capture_s=m.t_capture_s,
        event=m.event,
        reason=m.reason,
    )
    return [(Topic.FRAME_EVENT, own)]


_ZERO3 = (0.0, 0.0, 0.0)
_WANT_ARMED_WIRE: dict[bool | None, int] = {None: -1, False: 0, True: 1}


def _enc_tick(c: _Codec, r: Any) -> Encoded:
    m: ControlTick = r
    v = m.vehicle
    uav = v.uav
    cmd = m.command
    sp = m.setpoint
    own = c.msg(
        _PKG + "ControlTick",
        header=c.header(v.t_s, "ned"),
        t_s=v.t_s,
        has_uav=uav is not None,
        uav_t_s=0.0 if uav is None else uav.t_s,
        uav_pos_ned_m=_arr(_ZERO3 if uav is None else uav.pos_ned_m),
        uav_vel_ned_m_s=_arr(_ZERO3 if uav is None else uav.vel_ned_m_s),
        uav_acc_ned_m_s2=_arr(_ZERO3 if uav is None else uav.acc_ned_m_s2),
        uav_roll_rad=0.0 if uav is None else uav.roll_rad,
        uav_pitch_rad=0.0 if uav is None else uav.pitch_rad,
        uav_yaw_rad=0.0 if uav is None else uav.yaw_rad,
        uav_yaw_rate_rad_s=0.0 if uav is None else uav.yaw_rate_rad_s,
        heartbeat_age_s=v.heartbeat_age_s,
        telemetry_age_s=v.telemetry_age_s,
        armed=v.armed,
        offboard=v.offboard,
        landed=v.landed.value,
        has_battery=v.battery_frac is not None,
        battery_frac=0.0 if v.battery_frac is None else v.battery_frac,
        n_frames=m.n_frames,
        n_observations=m.n_observations,
        n_ident_started=m.n_ident_started,
        n_ident_applied=m.n_ident_applied,
        has_command=cmd is not None,
        reference="" if cmd is None else cmd.reference.value,
        stream=cmd is not None and cmd.stream,
        want_mode="" if cmd is None else cmd.want_mode.value,
        want_armed=_WANT_ARMED_WIRE[None if cmd is None else cmd.want_armed],
        j2_enabled=cmd is not None and cmd.j2_enabled,
        height_above_pad_m=0.0 if cmd is None else cmd.height_above_pad_m,
        climb_rate_m_s=0.0 if cmd is None else cmd.climb_rate_m_s,
        descent_rate_m_s=0.0 if cmd is None else cmd.descent_rate_m_s,
        keep_station=cmd is not None and cmd.keep_station,
        has_setpoint=sp is not None,
        setpoint_t_s=0.0 if sp is None else sp.t_s,
        setpoint_vel_ned_m_s=_arr(_ZERO3 if sp is None else sp.vel_ned_m_s),
        setpoint_yaw_rate_rad_s=0.0 if sp is None else sp.yaw_rate_rad_s,
        setpoint_hold=sp is not None and sp.hold,
        prediction_source=m.prediction_source,
        hold_reason=m.hold_reason,
        compute_s=m.compute_s,
        wall_s=m.wall_s,
        cpu_s=m.cpu_s,
        error=m.error,
    )
    return [(Topic.CONTROL_TICK, own)]


def _enc_health(c: _Codec, r: Any) -> Encoded:
    h: HealthReport = r
    t = c.store.types
    status = t["diagnostic_msgs/msg/DiagnosticStatus"](
        level=HEALTH_LEVELS.index(h.level),
        name=h.name,
        message=h.message,
        hardware_id="zerotilt",
        values=[t["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in h.values],
    )
    view = t["diagnostic_msgs/msg/DiagnosticArray"](header=c.header(h.t_s), status=[status])
    return [(Topic.DIAGNOSTICS, view)]


def _enc_image(c: _Codec, r: Any) -> Encoded:
    f: CameraFrame = r
    msg = c.msg(
        "sensor_msgs/msg/CompressedImage",
        header=c.header(f.t_s, FRAME_CAMERA),
        format="jpeg",
        data=np.frombuffer(f.jpeg, dtype=np.uint8),
    )
    return [(Topic.CAMERA_IMAGE, msg)]


def _enc_run_info(c: _Codec, r: Any) -> Encoded:
    info: RunInfo = r
    own = c.msg(
        _PKG + "RunInfo",
        header=c.header(0.0),
        software_version=info.software_version,
        config_toml=info.config_toml,
        command=info.command,
        epoch_offset_ns=info.epoch_offset_ns,
    )
    return [(Topic.RUN_INFO, own)]


_ENCODERS: dict[type, Callable[[_Codec, Any], Encoded]] = {
    DeckObservation: _enc_deck,
    UavState: _enc_uav,
    VelocitySetpoint: _enc_setpoint,
    PadPoseInCamera: _enc_pad,
    PredictionRecord: _enc_prediction,
    Identification: _enc_modes,
    IdentificationStarted: _enc_identify_start,
    MpcSolution: _enc_mpc,
    MissionTransition: _enc_transition,
    HealthReport: _enc_health,
    CameraFrame: _enc_image,
    RunInfo: _enc_run_info,
    CoreStart: _enc_core_start,
    FrameEvent: _enc_frame_event,
    ControlTick: _enc_tick,
}


def decode(topic: str, msg: Any, epoch_offset_ns: int) -> list[LogRecord]:
    """Our records from one message of a zerotilt log (standard view topics other than health and
    images decode to nothing: their exact twins carry the same record)."""
    handler = _DECODERS.get(topic)
    return [] if handler is None else handler(msg, epoch_offset_ns)


def _stamp_t(header: Any, epoch_offset_ns: int) -> float:
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return t_from_stamp_ns(ns, epoch_offset_ns)


def _dec_deck(m: Any, _: int) -> list[LogRecord]:
    return [
        DeckObservation(
            t_s=float(m.t_s),
            pos_ned_m=_vec3(m.pos_ned_m),
            roll_rad=float(m.roll_rad),
            pitch_rad=float(m.pitch_rad),
            yaw_rad=float(m.yaw_rad),
            tilt_noise_rad=float(m.tilt_noise_rad),
            pos_noise_m=float(m.pos_noise_m),
        )
    ]


def _dec_uav(m: Any, _: int) -> list[LogRecord]:
    return [
        UavState(
            t_s=float(m.t_s),
            pos_ned_m=_vec3(m.pos_ned_m),
            vel_ned_m_s=_vec3(m.vel_ned_m_s),
            acc_ned_m_s2=_vec3(m.acc_ned_m_s2),
            roll_rad=float(m.roll_rad),
            pitch_rad=float(m.pitch_rad),
            yaw_rad=float(m.yaw_rad),
            yaw_rate_rad_s=float(m.yaw_rate_rad_s),
        )
    ]


def _dec_setpoint(m: Any, _: int) -> list[LogRecord]:
    return [
        VelocitySetpoint(
            t_s=float(m.t_s),
            vel_ned_m_s=_vec3(m.vel_ned_m_s),
            yaw_rate_rad_s=float(m.yaw_rate_rad_s),
            hold=bool(m.hold),
        )
    ]


def _dec_pad(m: Any, _: int) -> list[LogRecord]:
    return [
        PadPoseInCamera(
            t_s=float(m.t_s),
            t_cam_pad_m=_vec3(m.t_cam_pad_m),
            rvec_cam_pad=_vec3(m.rvec_cam_pad),
            n_tags=int(m.n_tags),
            reproj_err_px=float(m.reproj_err_px),
        )
    ]


def _dec_prediction(m: Any, _: int) -> list[LogRecord]:
    pred = DeckPrediction(
        t0_s=float(m.t0_s),
        dt_s=float(m.dt_s),
        roll_rad=_arr(m.roll_rad),
        pitch_rad=_arr(m.pitch_rad),
        z_ned_m=_arr(m.z_ned_m),
    )
    return [
        PredictionRecord(
            t_s=float(m.t_s),
            method=str(m.method),
            prediction=pred,
            n_observations=_uncount(m.n_observations),
            n_identifications=_uncount(m.n_identifications),
        )
    ]


def _dec_modes(m: Any, _: int) -> list[LogRecord]:
    modes = tuple(
        ModeEstimate(axis=str(a), frequency_hz=float(f), amplitude=float(amp), phase_rad=float(ph))
        for a, f, amp, ph in zip(m.axis, m.frequency_hz, m.amplitude, m.phase_rad, strict=True)
    )
    return [
        Identification(
            t_s=float(m.t_s),
            method=str(m.method),
            modes=modes,
            accuracy=float(m.accuracy),
            t_started_s=float(m.t_started_s),
            n_observations=_uncount(m.n_observations),
        )
    ]


def _dec_identify_start(m: Any, _: int) -> list[LogRecord]:
    return [
        IdentificationStarted(
            t_s=float(m.t_s), method=str(m.method), n_observations=_uncount(m.n_observations)
        )
    ]


def _dec_mpc(m: Any, _: int) -> list[LogRecord]:
    return [
        MpcSolution(
            t_s=float(m.t_s),
            solve_time_s=float(m.solve_time_s),
            cost=float(m.cost),
            iterations=int(m.iterations),
            status=str(m.status),
            j2_enabled=bool(m.j2_enabled),
            vel_cmd_ned_m_s=_vec3(m.vel_cmd_ned_m_s),
            yaw_rate_cmd_rad_s=float(m.yaw_rate_cmd_rad_s),
            plan_dt_s=float(m.plan_dt_s),
            plan_z_ned_m=tuple(float(v) for v in m.plan_z_ned_m),
        )
    ]


def _dec_transition(m: Any, _: int) -> list[LogRecord]:
    return [
        MissionTransition(
            t_s=float(m.t_s), from_state=str(m.from_state), to_state=str(m.to_state), reason=str(m.reason)
        )
    ]


def _dec_core_start(m: Any, _: int) -> list[LogRecord]:
    return [
        CoreStart(
            t_s=float(m.t_s),
            method=str(m.method),
            waves_method=str(m.waves_method),
            seed=int(m.seed),
            prediction_n=int(m.prediction_n),
            code_digest=str(m.code_digest),
        )
    ]


def _dec_frame_event(m: Any, _: int) -> list[LogRecord]:
    return [
        FrameEvent(
            t_s=float(m.t_s), t_capture_s=float(m.t_capture_s), event=str(m.event), reason=str(m.reason)
        )
    ]


_WANT_ARMED_VALUE: dict[int, bool | None] = {v: k for k, v in _WANT_ARMED_WIRE.items()}


def _dec_tick(m: Any, _: int) -> list[LogRecord]:
    uav = None
    if bool(m.has_uav):
        uav = UavState(
            t_s=float(m.uav_t_s),
            pos_ned_m=_vec3(m.uav_pos_ned_m),
            vel_ned_m_s=_vec3(m.uav_vel_ned_m_s),
            acc_ned_m_s2=_vec3(m.uav_acc_ned_m_s2),
            roll_rad=float(m.uav_roll_rad),
            pitch_rad=float(m.uav_pitch_rad),
            yaw_rad=float(m.uav_yaw_rad),
            yaw_rate_rad_s=float(m.uav_yaw_rate_rad_s),
        )
    vehicle = VehicleStatus(
        t_s=float(m.t_s),
        uav=uav,
        heartbeat_age_s=float(m.heartbeat_age_s),
        telemetry_age_s=float(m.telemetry_age_s),
        armed=bool(m.armed),
        offboard=bool(m.offboard),
        landed=Landed(str(m.landed)),
        battery_frac=float(m.battery_frac) if bool(m.has_battery) else None,
    )
    command = None
    if bool(m.has_command):
        want = int(m.want_armed)
        if want not in _WANT_ARMED_VALUE:
            raise ValueError(f"ControlTick.want_armed must be -1, 0 or 1, got {want}")
        command = MissionCommand(
            reference=Reference(str(m.reference)),
            stream=bool(m.stream),
            want_mode=ModeRequest(str(m.want_mode)),
            want_armed=_WANT_ARMED_VALUE[want],
            j2_enabled=bool(m.j2_enabled),
            height_above_pad_m=float(m.height_above_pad_m),
            climb_rate_m_s=float(m.climb_rate_m_s),
            descent_rate_m_s=float(m.descent_rate_m_s),
            keep_station=bool(m.keep_station),
        )
    setpoint = None
    if bool(m.has_setpoint):
        setpoint = VelocitySetpoint(
            t_s=float(m.setpoint_t_s),
            vel_ned_m_s=_vec3(m.setpoint_vel_ned_m_s),
            yaw_rate_rad_s=float(m.setpoint_yaw_rate_rad_s),
            hold=bool(m.setpoint_hold),
        )
    return [
        ControlTick(
            vehicle=vehicle,
            n_frames=int(m.n_frames),
            n_observations=int(m.n_observations),
            n_ident_started=int(m.n_ident_started),
            n_ident_applied=int(m.n_ident_applied),
            setpoint=setpoint,
            command=command,
            prediction_source=str(m.prediction_source),
            hold_reason=str(m.hold_reason),
            compute_s=float(m.compute_s),
            wall_s=float(m.wall_s),
            cpu_s=float(m.cpu_s),
            error=str(m.error),
        )
    ]


def _dec_health(m: Any, epoch_offset_ns: int) -> list[LogRecord]:
    t_s = _stamp_t(m.header, epoch_offset_ns)
    out: list[LogRecord] = []
    for st in m.status:
        level = int(st.level)
        out.append(
            HealthReport(
                t_s=t_s,
                name=str(st.name),
                level=HEALTH_LEVELS[level] if 0 <= level < len(HEALTH_LEVELS) else "error",
                message=str(st.message),
                values=tuple((str(kv.key), str(kv.value)) for kv in st.values),
            )
        )
    return out


def _dec_image(m: Any, epoch_offset_ns: int) -> list[LogRecord]:
    data = np.asarray(m.data, dtype=np.uint8).tobytes()
    return [CameraFrame(t_s=_stamp_t(m.header, epoch_offset_ns), jpeg=data)]


def _dec_run_info(m: Any, _: int) -> list[LogRecord]:
    return [
        RunInfo(
            software_version=str(m.software_version),
            config_toml=str(m.config_toml),
            command=str(m.command),
            epoch_offset_ns=int(m.epoch_offset_ns),
        )
    ]


_DECODERS: dict[str, Callable[[Any, int], list[LogRecord]]] = {
    Topic.RUN_INFO: _dec_run_info,
    Topic.DECK_OBSERVATION: _dec_deck,
    Topic.UAV_STATE: _dec_uav,
    Topic.SETPOINT: _dec_setpoint,
    Topic.PAD_POSE: _dec_pad,
    Topic.DECK_PREDICTION: _dec_prediction,
    Topic.DECK_MODES: _dec_modes,
    Topic.DECK_IDENTIFY_START: _dec_identify_start,
    Topic.MPC_SOLUTION: _dec_mpc,
    Topic.MISSION_TRANSITION: _dec_transition,
    Topic.DIAGNOSTICS: _dec_health,
    Topic.CAMERA_IMAGE: _dec_image,
    Topic.CORE_START: _dec_core_start,
    Topic.FRAME_EVENT: _dec_frame_event,
    Topic.CONTROL_TICK: _dec_tick,
}
