"""Topics, message definitions and the conversion between our records and ROS 2 messages.

Frames at this boundary: our world frame is NED and bodies are FRD (:mod:`companion.core.frames`);
ROS (REP 103/105) uses ENU world frames and FLU bodies. Standard-type topics (the ones Foxglove,
PlotJuggler and ``ros2 bag`` show) are converted to ENU/FLU here, with ``frame_id`` "map" (ENU) or
"camera_optical". The project's own ``zerotilt_msgs`` topics keep our NED records bit for bit (the
float64 ``t_s`` field is the process clock) and are what :mod:`companion.replay` reads; their
definitions and codec are derived from the record dataclasses (:mod:`.derive`, one
:class:`~companion.io.flight_log.derive.MessageSpec` each in ``_SPECS``), the standard views are
written by hand below.

Topics (all stamps: ``round(t_s * 1e9) + epoch_offset_ns``; the run information is stamped at the
run's start, so the log's timeline begins there):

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
/camera/camera_info                     sensor_msgs/msg/CameraInfo (start, images)  camera_optical
/diagnostics                            diagnostic_msgs/msg/DiagnosticArray         -
/tf                                     tf2_msgs/msg/TFMessage                      map -> base_link, deck
/rosout                                 rcl_interfaces/msg/Log (the text log)       -
======================================  ==========================================  ==================

The last three carry what :func:`companion.core.pipeline.tick` needs (the vehicle status, the
frame arrivals, the snapshot's event counts, the reported compute time), so replay re-runs the
mission and the controller on exactly the recorded inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from companion.core.frames import Vec3, enu_from_ned, rotation_ned_from_body
from companion.core.records import (
    DeckObservation,
    PadPoseInCamera,
    UavState,
    VelocitySetpoint,
)
from companion.io.flight_log.derive import MessageSpec, OwnCodec
from companion.io.flight_log.records import (
    HEALTH_LEVELS,
    TEXT_LOG_LEVELS,
    CameraFrame,
    CameraModel,
    ControlTick,
    CoreStart,
    FrameEvent,
    HealthReport,
    Identification,
    IdentificationStarted,
    LogRecord,
    MissionTransition,
    MpcSolution,
    PredictionRecord,
    RunInfo,
    TextLog,
)

__all__ = [
    "OWN_CODECS",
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
    CAMERA_INFO = "/camera/camera_info"
    DIAGNOSTICS = "/diagnostics"
    TF = "/tf"
    ROSOUT = "/rosout"


FRAME_NED = "ned"
FRAME_ENU = "map"
FRAME_CAMERA = "camera_optical"
FRAME_BODY = "base_link"
FRAME_DECK = "deck"

# One line per logged record with its own message: everything else about it is derived.
_SPECS: tuple[MessageSpec, ...] = (
    MessageSpec(
        record=RunInfo,
        name="RunInfo",
        topic=Topic.RUN_INFO,
        stamp=lambda r: 0.0 if r.t_start_s is None else r.t_start_s,
    ),
    MessageSpec(
        record=DeckObservation, name="DeckObservation", topic=Topic.DECK_OBSERVATION, frame_id=FRAME_NED
    ),
    MessageSpec(
        record=PredictionRecord,
        name="DeckPrediction",
        topic=Topic.DECK_PREDICTION,
        frame_id=FRAME_NED,
        inline=frozenset({"prediction"}),
    ),
    MessageSpec(
        record=Identification, name="IdentifiedModes", topic=Topic.DECK_MODES, inline=frozenset({"modes"})
    ),
    MessageSpec(record=IdentificationStarted, name="IdentificationStarted", topic=Topic.DECK_IDENTIFY_START),
    MessageSpec(record=UavState, name="UavState", topic=Topic.UAV_STATE, frame_id=FRAME_NED),
    MessageSpec(record=VelocitySetpoint, name="VelocitySetpoint", topic=Topic.SETPOINT, frame_id=FRAME_NED),
    MessageSpec(record=PadPoseInCamera, name="PadPoseInCamera", topic=Topic.PAD_POSE, frame_id=FRAME_CAMERA),
    MessageSpec(record=MpcSolution, name="MpcSolution", topic=Topic.MPC_SOLUTION, frame_id=FRAME_NED),
    MessageSpec(record=MissionTransition, name="MissionTransition", topic=Topic.MISSION_TRANSITION),
    MessageSpec(record=CoreStart, name="CoreStart", topic=Topic.CORE_START),
    MessageSpec(record=FrameEvent, name="FrameEvent", topic=Topic.FRAME_EVENT),
    # the vehicle status (ages may be +inf: never), snapshot counts, setpoint, command, compute time
    MessageSpec(
        record=ControlTick,
        name="ControlTick",
        topic=Topic.CONTROL_TICK,
        frame_id=FRAME_NED,
        inline=frozenset({"vehicle", "command"}),
        flags={"vehicle.battery_frac": "has_battery"},
    ),
)

OWN_CODECS: dict[type, OwnCodec] = {spec.record: OwnCodec(spec) for spec in _SPECS}
_OWN_BY_TOPIC: dict[str, OwnCodec] = {c.spec.topic: c for c in OWN_CODECS.values()}

TOPIC_TYPES: dict[str, str] = {
    **{c.spec.topic: c.typename for c in OWN_CODECS.values()},
    Topic.DECK_POSE: "geometry_msgs/msg/PoseStamped",
    Topic.UAV_POSE: "geometry_msgs/msg/PoseStamped",
    Topic.SETPOINT_VELOCITY: "geometry_msgs/msg/TwistStamped",
    Topic.CAMERA_IMAGE: "sensor_msgs/msg/CompressedImage",
    Topic.CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
    Topic.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    Topic.TF: "tf2_msgs/msg/TFMessage",
    Topic.ROSOUT: "rcl_interfaces/msg/Log",
}


# NED <-> ENU world axes and FRD <-> FLU body axes (both involutions).
_P_WORLD = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_P_BODY = np.diag([1.0, -1.0, -1.0])


def build_typestore(own: Mapping[str, str] | None = None) -> Typestore:
    """ROS 2 Humble's standard types plus ``zerotilt_msgs`` (a new store each call: no shared state).

    ``own``: message name -> ``.msg`` text to register instead of the current definition (a log's
    own, older definitions when reading it back)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for codec in OWN_CODECS.values():
        text = (own or {}).get(codec.typename, codec.msg_text)
        types.update(get_types_from_msg(text.strip() + "\n", codec.typename))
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
        """A PoseStamped in "map" (ENU/FLU) of a NED position and FRD attitude."""
        t = self.store.types
        px, py, pz = enu_from_ned(pos_ned_m)
        qx, qy, qz, qw = quat_enu_flu_from_euler_ned_frd(roll, pitch, yaw)
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=px, y=py, z=pz),
            orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        return t["geometry_msgs/msg/PoseStamped"](header=self.header(t_s, FRAME_ENU), pose=pose)

    def tf(self, t_s: float, child: str, pos_ned_m: Vec3, roll: float, pitch: float, yaw: float) -> Any:
        """A TFMessage with the one transform map -> ``child`` (ENU/FLU) of a NED/FRD pose."""
        t = self.store.types
        px, py, pz = enu_from_ned(pos_ned_m)
        qx, qy, qz, qw = quat_enu_flu_from_euler_ned_frd(roll, pitch, yaw)
        tr = t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=px, y=py, z=pz),
            rotation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
        )
        stamped = t["geometry_msgs/msg/TransformStamped"](
            header=self.header(t_s, FRAME_ENU), child_frame_id=child, transform=tr
        )
        return t["tf2_msgs/msg/TFMessage"](transforms=[stamped])


Encoded = list[tuple[str, Any]]


def encode(codec: _Codec, record: LogRecord) -> Encoded:
    """(topic, message) pairs for ``record``: its exact zerotilt_msgs form and any standard view."""
    out: Encoded = []
    own = OWN_CODECS.get(type(record))
    if own is not None:
        header = codec.header(own.stamp_s(record), own.spec.frame_id)
        out.append((own.spec.topic, codec.msg(own.typename, header=header, **own.values(record))))
    view = _VIEWS.get(type(record))
    if view is not None:
        out += view(codec, record)
    if not out:
        raise TypeError(f"no flight-log topic for records of type {type(record).__name__}")
    return out


def _view_deck(c: _Codec, r: Any) -> Encoded:
    obs: DeckObservation = r
    pose = (obs.t_s, obs.pos_ned_m, obs.roll_rad, obs.pitch_rad, obs.yaw_rad)
    return [(Topic.DECK_POSE, c.pose_stamped(*pose)), (Topic.TF, c.tf(pose[0], FRAME_DECK, *pose[1:]))]


def _view_uav(c: _Codec, r: Any) -> Encoded:
    s: UavState = r
    pose = (s.t_s, s.pos_ned_m, s.roll_rad, s.pitch_rad, s.yaw_rad)
    return [(Topic.UAV_POSE, c.pose_stamped(*pose)), (Topic.TF, c.tf(pose[0], FRAME_BODY, *pose[1:]))]


def _view_setpoint(c: _Codec, r: Any) -> Encoded:
    sp: VelocitySetpoint = r
    t = c.store.types
    vx, vy, vz = enu_from_ned(sp.vel_ned_m_s)
    twist = t["geometry_msgs/msg/Twist"](
        linear=t["geometry_msgs/msg/Vector3"](x=vx, y=vy, z=vz),
        # yaw rate about down (NED) is minus the rate about up (ENU)
        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=-sp.yaw_rate_rad_s),
    )
    return [
        (
            Topic.SETPOINT_VELOCITY,
            t["geometry_msgs/msg/TwistStamped"](header=c.header(sp.t_s, FRAME_ENU), twist=twist),
        )
    ]


def _view_health(c: _Codec, r: Any) -> Encoded:
    h: HealthReport = r
    t = c.store.types
    status = t["diagnostic_msgs/msg/DiagnosticStatus"](
        level=HEALTH_LEVELS.index(h.level),
        name=h.name,
        message=h.message,
        hardware_id="zerotilt",
        values=[t["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in h.values],
    )
    return [
        (Topic.DIAGNOSTICS, t["diagnostic_msgs/msg/DiagnosticArray"](header=c.header(h.t_s), status=[status]))
    ]


def _view_image(c: _Codec, r: Any) -> Encoded:
    f: CameraFrame = r
    msg = c.msg(
        "sensor_msgs/msg/CompressedImage",
        header=c.header(f.t_s, FRAME_CAMERA),
        format="jpeg",
        data=np.frombuffer(f.jpeg, dtype=np.uint8),
    )
    return [(Topic.CAMERA_IMAGE, msg)]


def _view_text(c: _Codec, r: Any) -> Encoded:
    m: TextLog = r
    ns = stamp_ns(m.t_s, c.epoch_offset_ns)
    msg = c.msg(
        "rcl_interfaces/msg/Log",
        stamp=c.store.types["builtin_interfaces/msg/Time"](
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
        ),
        level=10 * (TEXT_LOG_LEVELS.index(m.level) + 1),
        name=m.name,
        msg=m.message,
        file=m.file,
        function=m.function,
        line=max(0, min(m.line, 2**32 - 1)),
    )
    return [(Topic.ROSOUT, msg)]


def _arr(values: Any) -> npt.NDArray[np.float64]:
    return np.asarray(values, dtype=np.float64)


def _view_camera(c: _Codec, r: Any) -> Encoded:
    m: CameraModel = r
    k = [m.fx_px, 0.0, m.cx_px, 0.0, m.fy_px, m.cy_px, 0.0, 0.0, 1.0]
    p = [m.fx_px, 0.0, m.cx_px, 0.0, 0.0, m.fy_px, m.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0]
    t = c.store.types
    msg = t["sensor_msgs/msg/CameraInfo"](
        header=c.header(m.t_s, FRAME_CAMERA),
        height=m.height_px,
        width=m.width_px,
        distortion_model="plumb_bob",
        d=_arr(m.distortion),
        k=_arr(k),
        r=_arr([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
        p=_arr(p),
        binning_x=0,
        binning_y=0,
        roi=t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )
    return [(Topic.CAMERA_INFO, msg)]


# The standard-type views, written by hand (frames converted NED/FRD -> ENU/FLU here).
_VIEWS: dict[type, Callable[[_Codec, Any], Encoded]] = {
    DeckObservation: _view_deck,
    UavState: _view_uav,
    VelocitySetpoint: _view_setpoint,
    HealthReport: _view_health,
    CameraFrame: _view_image,
    TextLog: _view_text,
    CameraModel: _view_camera,
}


def decode(topic: str, msg: Any, epoch_offset_ns: int) -> list[LogRecord]:
    """Our records from one message of a zerotilt log. Standard views other than health, images and
    the text log decode to nothing: their exact twins (or, for CameraInfo and /tf, the run's config
    and the pose records) carry the same."""
    own = _OWN_BY_TOPIC.get(topic)
    if own is not None:
        return [own.record(msg)]
    handler = _VIEW_DECODERS.get(topic)
    return [] if handler is None else handler(msg, epoch_offset_ns)


def _stamp_t(header: Any, epoch_offset_ns: int) -> float:
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return t_from_stamp_ns(ns, epoch_offset_ns)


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


def _dec_text(m: Any, epoch_offset_ns: int) -> list[LogRecord]:
    ns = int(m.stamp.sec) * 1_000_000_000 + int(m.stamp.nanosec)
    index = min(len(TEXT_LOG_LEVELS) - 1, max(0, int(m.level) // 10 - 1))
    return [
        TextLog(
            t_s=t_from_stamp_ns(ns, epoch_offset_ns),
            level=TEXT_LOG_LEVELS[index],
            name=str(m.name),
            message=str(m.msg),
            file=str(m.file),
            function=str(m.function),
            line=int(m.line),
        )
    ]


_VIEW_DECODERS: dict[str, Callable[[Any, int], list[LogRecord]]] = {
    Topic.DIAGNOSTICS: _dec_health,
    Topic.CAMERA_IMAGE: _dec_image,
    Topic.ROSOUT: _dec_text,
}
