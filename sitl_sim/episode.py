"""One landing in lockstep simulated time: the SITL world driven by the companion's own core.

:func:`run_landing` flies the full mission — from hovering near the pad to touchdown or give-up —
with :mod:`companion.core.pipeline` (the functions the asyncio app calls in flight) against
:class:`sitl_sim.lockstep.LockstepSim`. No sockets, no wall clock in the loop: the result is a pure
function of the spec and the config, so campaigns can run it anywhere and compare seeds.

Fidelities
    ``numeric``: the deck's true pose at each frame, and the controller is given the true future
    (the paper's numerical comparison, with the SITL's drone, wind and contact).
    ``fast``: the SITL's pose-noise camera (true pad pose in the camera frame plus the paper's
    tag noise) through the companion's world-frame fusion and deck-motion estimator.
    ``render``: rendered 2 MP frames through the companion's AprilTag detector, fusion and estimator.
The ``oracle`` method is always given the true future; it is the physical limit to report against.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from companion.config.model import Config
from companion.core.control.methods import LANDING_METHODS, METHOD_NAMES
from companion.core.mission.records import Landed, MissionState, Transition
from companion.core.mission.requests import AutopilotView, Request, pending_requests
from companion.core.pipeline import (
    CoreSetup,
    CoreState,
    TickOutput,
    VehicleStatus,
    apply_identification,
    fuse_pad_pose,
    identification_window,
    init_core,
    make_core,
    on_deck_observation,
    on_frame,
    report_compute,
    tick,
)
from companion.core.records import DeckObservation, DeckPrediction, UavState
from companion.core.touchdown import landing_gate_s
from companion.core.vision.detect import CornerRefinement, TagDetector
from companion.core.vision.pipeline import FrameStep, TrackState, VisionContext, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.core.waves import WavesError
from companion.io.calibration import camera_model_from_config
from sitl_sim.autopilot import Px4Mode
from sitl_sim.camera import SimFrame
from sitl_sim.contact import BOUNCED, Touchdown, landing_outcome
from sitl_sim.future import TrueFuture
from sitl_sim.lockstep import LockstepSim
from sitl_sim.seas import AnyDeck, make_deck_motion

__all__ = ["FIDELITIES", "METHODS", "LandingResult", "LandingSpec", "TickProbe", "run_landing"]

FIDELITIES: tuple[str, ...] = ("numeric", "fast", "render")
METHODS: tuple[str, ...] = METHOD_NAMES  # the landing-method registry's names
_TELEMETRY_DT_S = 0.01  # 100 Hz, PX4's ATTITUDE rate on an onboard link
_TELEMETRY_KEEP = 200  # 2 s of samples for capture-time interpolation
# Beyond a tracker's ROI the detector reads only what the edge refinement samples: +-6 px normal
# to an edge found inside the ROI, plus the bilinear neighbour.
_ROI_RENDER_MARGIN_PX = 16

TickProbe = Callable[[LockstepSim, TickOutput, UavState], None]
"""Called after every control tick with the simulator, the tick's output and the latest telemetry
sample. It observes only (the bit-exact reference test digests it, `bench wind` reads the
simulator's truth through it) and must not change what it is given."""


@dataclass(frozen=True, kw_only=True)
class LandingSpec:
    """One landing to fly: sea scenario, mean wind (m/s), controller method, fidelity, seed."""

    scenario: str
    wind_m_s: float
    method: str
    fidelity: str
    seed: int

    def __post_init__(self) -> None:
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {self.fidelity!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if not (math.isfinite(self.wind_m_s) and self.wind_m_s >= 0.0):
            raise ValueError(f"wind must be finite and >= 0 m/s, got {self.wind_m_s!r}")

    def key(self) -> str:
        """A stable identifier (resume key)."""
        return f"{self.scenario}|{self.wind_m_s:g}|{self.method}|{self.fidelity}|{self.seed}"


@dataclass(frozen=True, kw_only=True)
class LandingResult:
    """How one landing ended.

    ``outcome``: ``landed`` (safe touchdown on the pad), ``tipped``/``slid`` (touched the pad beyond the
    contact limits), ``bounced`` (touched the pad gently and flew on:
    :func:`~sitl_sim.contact.landing_outcome`), ``missed`` (touched down off the pad), ``timeout`` (no
    touchdown within the episode's limit), ``aborted`` (the mission gave up). ``tilt_deg``: deck tilt at
    the first touchdown; ``rel_vz_m_s``: relative speed along the deck normal then; ``offset_m``: lateral
    offset from the pad centre; ``gate_to_touchdown_s``: from the landing gate's first opening to
    touchdown; ``aborts``: reacquisitions + confidence drops + MPC faults (the mission's own retries);
    ``wave_offs``: committed descents the descent gate (``mission.descent_gate``) broke off and climbed
    away from, to wait for a level deck again (not a fault, so not counted in ``aborts``).
    """

    spec: LandingSpec
    outcome: str
    tilt_deg: float | None
    rel_vz_m_s: float | None
    offset_m: float | None
    gate_to_touchdown_s: float | None
    aborts: int
    sim_time_s: float
    wall_time_s: float
    wave_offs: int = 0
    mpc_p50_ms: float | None = None
    mpc_p99_ms: float | None = None
    detail: str = ""

    def to_json(self) -> dict[str, Any]:
        doc = dataclasses.asdict(self)
        doc["spec"] = dataclasses.asdict(self.spec)
        return doc

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> LandingResult:
        fields = {f.name for f in dataclasses.fields(cls)}
        kwargs = {k: v for k, v in doc.items() if k in fields}
        kwargs["spec"] = LandingSpec(**doc["spec"])
        return cls(**kwargs)


def episode_config(spec: LandingSpec, cfg: Config) -> Config:
    """The config of one episode: the spec's sea, wind and seed; the drone starting airborne near the
    pad at about hover height, offset by a seeded random 0.5-1.5 m (what the search/align phases fix);
    the mission engaging by itself (``mission.auto_engage``)."""
    rng = np.random.default_rng([spec.seed, 0xE915])
    bearing = float(rng.uniform(0.0, 2.0 * math.pi))
    dist_m = float(rng.uniform(0.5, 1.5))
    base = cfg.sim.boat_pos_ned_m
    sim = dataclasses.replace(
        cfg.sim,
        scenario=spec.scenario,
        wind_mean_m_s=spec.wind_m_s,
        seed=spec.seed,
        boat_pos_ned_m=(dist_m * math.cos(bearing), dist_m * math.sin(bearing), base[2]),
        start_alt_m=cfg.mission.hover_height_m - base[2],
        camera_mode="image" if spec.fidelity == "render" else "pose",
    )
    # a simulated landing flies by itself: no operator to engage it
    mission = dataclasses.replace(cfg.mission, auto_engage=True)
    return dataclasses.replace(cfg, sim=sim, mission=mission)


def _above_the_deck_at_start(cfg: Config, deck: AnyDeck) -> Config:
    """``cfg`` with the drone starting at least hover height above the pad as it is at t = 0 (a deck
    on a 3 m crest would otherwise start under the drone's landing gear: rough, tuning seeds)."""
    heave0_ned_m = float(np.asarray(deck.sample(np.array([0.0]))[2])[0])
    if heave0_ned_m >= 0.0:
        return cfg
    sim = dataclasses.replace(cfg.sim, start_alt_m=cfg.sim.start_alt_m - heave0_ned_m)
    return dataclasses.replace(cfg, sim=sim)


class _Episode:
    """The imperative loop around the pure core (kept small: everything decided is in the core)."""

    def __init__(self, spec: LandingSpec, cfg: Config) -> None:
        self.spec = spec
        deck = make_deck_motion(spec.scenario, spec.seed)
        self.cfg = _above_the_deck_at_start(episode_config(spec, cfg), deck)
        self.sim = LockstepSim(self.cfg, deck=deck)
        self.setup: CoreSetup = make_core(self.cfg, method=spec.method)
        self.state: CoreState = init_core(self.setup, self.sim.t_s, seed=spec.seed)
        self.samples: deque[UavState] = deque(maxlen=_TELEMETRY_KEEP)
        self.samples.append(self.sim.uav_state())
        self.truth_future = spec.fidelity == "numeric" or LANDING_METHODS[spec.method].needs_true_future
        # the pad's z is the boat's plus the scenario's heave
        self.future = TrueFuture(deck, self.cfg.sim.boat_pos_ned_m[2])
        self.mpc_ms: list[float] = []
        self.transitions: list[Transition] = []
        self.vision = None
        self.track: TrackState | None = None
        if spec.fidelity == "render":
            self.vision = make_context(
                self.cfg.camera, self.cfg.vision, camera_model_from_config(self.cfg.camera)
            )
            self.detector = TagDetector(self.vision.detector_settings)
            self.track = TrackState()
        # cornerSubPix may walk any distance from the ROI: no window rendering with it
        self._window_render = self.cfg.vision.corner_refinement != CornerRefinement.SUBPIX.value

    # -- perception ------------------------------------------------------------------------
    def _perceive(self, frame: SimFrame) -> None:
        """One delivered frame into the core: the true deck pose (numeric) or the camera's pad pose
        (pose noise, or rendered and detected) through the app's fusion step. A pose-mode frame without
        a pose (the pad out of view) has nothing to perceive, in numeric fidelity too."""
        if frame.pose is None and frame.render_job is None and frame.image is None:
            return
        if self.spec.fidelity == "numeric":
            pad = self.sim.world.boat.pose(frame.t_capture_s)
            obs = DeckObservation(
                t_s=frame.t_capture_s,
                pos_ned_m=pad.pos_ned_m,
                roll_rad=pad.roll_rad,
                pitch_rad=pad.pitch_rad,
                yaw_rad=pad.yaw_rad,
                tilt_noise_rad=1e-3,
                pos_noise_m=1e-3,
            )
            self.state = on_deck_observation(self.setup, self.state, obs)
            return
        pose = frame.pose
        cov = None
        if frame.render_job is not None and self.vision is not None and self.track is not None:
            step = self._detect(frame, self.track, self.vision)
            self.track = step.state
            if not isinstance(step.outcome, PoseEstimate):
                return
            pose = step.outcome.pose
            cov = step.outcome.cov_rvec_tvec
        if pose is None:
            return
        tilt = None
        if self.cfg.camera.mount == "gimbal":  # as the app: the gimbal's report at capture, or no fusion
            if frame.camera_tilt_rad is None:
                return
            tilt = frame.camera_tilt_rad
        self.state, _ = fuse_pad_pose(
            self.setup, self.state, pose, list(self.samples), cov_rvec_tvec=cov, camera_tilt_rad=tilt
        )

    def _detect(self, frame: SimFrame, track: TrackState, vision: VisionContext) -> FrameStep:
        """Render the frame and run the app's vision step on it. While the tracker searches an ROI,
        only that ROI (plus :data:`_ROI_RENDER_MARGIN_PX` for the corner refinement) is rendered:
        the detector then reads nothing else, and the ROI's pixels are the full frame's to the last
        bit. When the step did not stay inside the ROI (no track, or it fell back to a full-frame
        search) the frame is rendered whole and the step repeated (the step is pure: the result is
        that of the whole frame)."""
        plan = track.plan
        roi = plan.roi if plan is not None and self._window_render else None
        if roi is not None:
            m = _ROI_RENDER_MARGIN_PX
            image = self.sim.render_frame(frame, window=(roi.x0 - m, roi.y0 - m, roi.x1 + m, roi.y1 + m))
            step = process_frame(image, frame.t_capture_s, track, vision, self.detector)
            if step.searched_roi and not step.fell_back:
                return step
        image = self.sim.render_frame(frame)
        return process_frame(image, frame.t_capture_s, track, vision, self.detector)

    # -- truth -----------------------------------------------------------------------------
    def _true_future(self, t_s: float) -> DeckPrediction:
        return self.future.prediction(t_s, self.cfg.control.dt_pred_s, self.setup.prediction_n)

    # -- the shell's duties: carry out the mission's requests --------------------------------
    def _carry_out(self, out: TickOutput) -> None:
        sim = self.sim
        if out.setpoint is not None:
            sim.offer_setpoint(out.setpoint)
        for request in pending_requests(out.command, self._autopilot(out)):  # carried out at once
            if request is Request.ARM:
                sim.arm()
            elif request is Request.DISARM:
                sim.disarm()
            elif request is Request.OFFBOARD:
                sim.set_mode(Px4Mode.OFFBOARD)
            elif request is Request.HOLD:
                sim.set_mode(Px4Mode.HOLD)
            else:
                sim.land()

    def _autopilot(self, out: TickOutput) -> AutopilotView:
        sim = self.sim
        return AutopilotView(
            armed=sim.armed,
            offboard=sim.mode is Px4Mode.OFFBOARD,
            holding=sim.mode is Px4Mode.HOLD,
            landing=sim.mode is Px4Mode.LAND,
            setpoints_flowing=out.setpoint is not None,  # lockstep: the setpoint just offered is in
        )

    def _vehicle(self) -> VehicleStatus:
        sim = self.sim
        return VehicleStatus(
            t_s=sim.t_s,
            uav=self.samples[-1],
            heartbeat_age_s=0.0,
            telemetry_age_s=0.0,
            armed=sim.armed,
            offboard=sim.mode is Px4Mode.OFFBOARD,
            landed=Landed.from_mav_landed_state(sim.landed_state),
            battery_frac=sim.battery().remaining_frac,
        )

    def run(self, max_sim_s: float, probe: TickProbe | None = None) -> LandingResult:
        wall0 = time.perf_counter()
        sim, setup = self.sim, self.setup
        period_s = 1.0 / self.cfg.control.rate_hz
        next_tick_s = sim.t_s
        while sim.t_s < max_sim_s and not self.state.mission.state.terminal:
            sim.step(_TELEMETRY_DT_S)
            self.samples.append(sim.uav_state())
            for frame in sim.camera_output(render=False):
                self.state = on_frame(self.state, frame.t_delivery_s)
                self._perceive(frame)
            self.state, window = identification_window(setup, self.state, sim.t_s)
            if window is not None:
                try:
                    modes = setup.estimator.identify(window)
                except WavesError:
                    modes = None
                if modes is not None:
                    self.state = apply_identification(setup, self.state, modes)
            if sim.t_s + 1e-9 >= next_tick_s:
                next_tick_s += period_s
                truth = self._true_future(sim.t_s) if self.truth_future else None
                t0 = time.perf_counter()
                self.state, out = tick(setup, self.state, self._vehicle(), truth_prediction=truth)
                elapsed_s = time.perf_counter() - t0
                if out.control is not None:
                    self.mpc_ms.append(1e3 * elapsed_s)
                # Lockstep runs are reproducible: compute time is recorded, not fed back as overruns.
                self.state = report_compute(setup, self.state, out, 0.0)
                self.transitions.extend(out.transitions)
                self._carry_out(out)
                if probe is not None:
                    probe(sim, out, self.samples[-1])
        return self._result(time.perf_counter() - wall0)

    def _result(self, wall_s: float) -> LandingResult:
        status = self.state.mission
        truth = self.sim.truth()
        touch: Touchdown | None = truth.touchdowns[0] if truth.touchdowns else None
        aborts = status.reacquires + status.confidence_drops + status.mpc_faults
        p50 = float(np.percentile(self.mpc_ms, 50)) if self.mpc_ms else None
        p99 = float(np.percentile(self.mpc_ms, 99)) if self.mpc_ms else None
        common: dict[str, Any] = {
            "spec": self.spec,
            "aborts": aborts,
            "wave_offs": self.state.wave_offs,
            "sim_time_s": self.sim.t_s,
            "wall_time_s": wall_s,
            "mpc_p50_ms": p50,
            "mpc_p99_ms": p99,
        }
        if touch is None:
            outcome = "aborted" if status.state is MissionState.ABORTED else "timeout"
            return LandingResult(
                outcome=outcome,
                tilt_deg=None,
                rel_vz_m_s=None,
                offset_m=None,
                gate_to_touchdown_s=None,
                detail=f"mission ended in {status.state.value}: {_trail(self.transitions)}",
                **common,
            )
        gate = _first_gate_s(self.transitions)
        outcome = landing_outcome(touch.surface.value, touch.outcome.value, truth.attached)
        flew_on = " and flew on" if outcome == BOUNCED else ""
        return LandingResult(
            outcome=outcome,
            tilt_deg=math.degrees(touch.deck_tilt_rad),
            rel_vz_m_s=touch.rel_normal_speed_m_s,
            offset_m=touch.lateral_offset_m,
            gate_to_touchdown_s=None if gate is None else touch.t_s - gate,
            detail=f"touched {touch.surface.value}{flew_on}; mission ended in {status.state.value}",
            **common,
        )


def _first_gate_s(transitions: list[Transition]) -> float | None:
    """The landing gate as :mod:`companion.core.touchdown` defines it (the first entry into LAND)."""
    return landing_gate_s((t.t_s, t.to_state.value) for t in transitions)


def _trail(transitions: list[Transition], last: int = 4) -> str:
    return "; ".join(
        f"{t.t_s:.1f}s {t.from_state.value}->{t.to_state.value} ({t.reason})" for t in transitions[-last:]
    )


def run_landing(
    spec: LandingSpec, cfg: Config, *, max_sim_s: float = 240.0, probe: TickProbe | None = None
) -> LandingResult:
    """Fly one landing in lockstep simulated time (deterministic for a given spec and config);
    ``probe`` sees every tick (see :data:`TickProbe`)."""
    return _Episode(spec, cfg).run(max_sim_s, probe)
