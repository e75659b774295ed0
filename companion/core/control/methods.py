"""The landing methods by name, all with one step shape (do-mpc style: one ``step`` per method).

:data:`LANDING_METHODS` is the registry the pipeline, the campaign grid, the lockstep episode,
replay, the benchmarks and the CLI read: name -> :class:`MethodEntry` (how to build it from
``[control]``, a summary, whether it must be given the true future). A method is a pure step
function of one shape, :data:`StepFn` (``setup, state, uav, ref, prediction, landing_enabled, t_s
-> ControlOutput`` with the next state inside); ``make_method(name, cfg)`` wraps it with its setup
in a :class:`LandingMethod`, whose ``prediction_horizon_s`` says how far ahead the prediction
passed in must reach. Adding a method: its step function and one line in :data:`LANDING_METHODS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from types import MappingProxyType

from companion.config.sections.control import ControlConfig
from companion.core.control.baselines import planner_step, standard_step
from companion.core.control.errors import UnknownMethodError
from companion.core.control.mpc import mpc_ne_step
from companion.core.control.records import ControllerState, ControlOutput, ControlReference
from companion.core.control.tracker import MpcSetup, build_setup
from companion.core.records import DeckPrediction, UavState

__all__ = [
    "LANDING_METHODS",
    "METHOD_NAMES",
    "LandingMethod",
    "MethodEntry",
    "StepFn",
    "make_method",
]

StepFn = Callable[
    [MpcSetup, ControllerState, UavState, ControlReference, DeckPrediction | None, bool, float], ControlOutput
]


@dataclass(frozen=True, kw_only=True, eq=False)
class LandingMethod:
    """One landing method: its name, precomputed setup and step function."""

    name: str
    setup: MpcSetup
    step_fn: StepFn
    prediction_horizon_s: float

    def initial_state(self, seed: int = 0) -> ControllerState:
        """A cold state; ``seed`` drives the method's randomness (standard MPC's delay)."""
        return ControllerState(seed=seed)

    def step(
        self,
        state: ControllerState,
        uav: UavState,
        ref: ControlReference,
        prediction: DeckPrediction | None,
        landing_enabled: bool,
        t_s: float,
    ) -> ControlOutput:
        """One iteration at ``t_s``; see :func:`companion.core.control.mpc.mpc_ne_step`."""
        return self.step_fn(self.setup, state, uav, ref, prediction, landing_enabled, t_s)


@dataclass(frozen=True, kw_only=True)
class MethodEntry:
    """A registry line's value: ``build(name, cfg, setup)``, a one-line summary, whether the
    method must be given the true future (the oracle: a reference, not something that can fly), and
    ``relative_cost``: the expected wall time of one of its landings relative to mpc-ne's (harsh sea,
    7 m/s, fast fidelity), which campaigns read to start the longest landings first."""

    build: Callable[[str, ControlConfig, MpcSetup], LandingMethod]
    summary: str
    needs_true_future: bool = False
    relative_cost: float = 1.0


def _mpc_horizon_s(cfg: ControlConfig) -> float:
    return cfg.horizon_steps * cfg.dt_pred_s


def _tracker(step_fn: StepFn) -> Callable[[str, ControlConfig, MpcSetup], LandingMethod]:
    """A method that is the MPC tracker with ``step_fn``: its prediction covers the MPC horizon."""

    def build(name: str, cfg: ControlConfig, setup: MpcSetup) -> LandingMethod:
        return LandingMethod(
            name=name, setup=setup, step_fn=step_fn, prediction_horizon_s=_mpc_horizon_s(cfg)
        )

    return build


def _planner(
    horizon_of: Callable[[ControlConfig], float],
) -> Callable[[str, ControlConfig, MpcSetup], LandingMethod]:
    """The touchdown planner looking ``horizon_of(cfg)`` ahead (at least the MPC horizon)."""

    def build(name: str, cfg: ControlConfig, setup: MpcSetup) -> LandingMethod:
        horizon = max(horizon_of(cfg), _mpc_horizon_s(cfg))
        return LandingMethod(
            name=name,
            setup=setup,
            step_fn=partial(planner_step, horizon_s=horizon),
            prediction_horizon_s=horizon,
        )

    return build


# relative_cost from measured wall times per landing (harsh, 7 m/s, fast): standard 2.6 s (its random
# 0-100 s descent delay), mpc-ne 2.0 s, oracle 1.7 s, shrinking-horizon 1.5 s
LANDING_METHODS: Mapping[str, MethodEntry] = MappingProxyType(
    {
        "mpc-ne": MethodEntry(
            build=_tracker(mpc_ne_step), summary="MPC-NE: J1 + the landing cost J2 (paper)"
        ),
        "standard": MethodEntry(
            build=_tracker(standard_step),
            summary="standard MPC: J1 only, descends after a random delay",
            relative_cost=1.3,
        ),
        "shrinking-horizon": MethodEntry(
            build=_planner(lambda c: c.planner_horizon_s),
            summary="plans the lowest-tilt reachable touchdown on the prediction (SHMPC-like)",
            relative_cost=0.75,
        ),
        "oracle": MethodEntry(
            build=_planner(lambda c: c.oracle_horizon_s),
            summary="the same planner on the true future: the physical limit to report against",
            needs_true_future=True,
            relative_cost=0.85,
        ),
    }
)

METHOD_NAMES: tuple[str, ...] = tuple(LANDING_METHODS)


def make_method(name: str, cfg: ControlConfig, setup: MpcSetup | None = None) -> LandingMethod:
    """The method called ``name`` (one of :data:`METHOD_NAMES`) for ``cfg``; ``setup`` may be shared."""
    entry = LANDING_METHODS.get(name)
    if entry is None:
        raise UnknownMethodError(f"unknown landing method {name!r}; known: {', '.join(METHOD_NAMES)}")
    return entry.build(name, cfg, setup if setup is not None else build_setup(cfg))
