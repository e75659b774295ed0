"""The landing methods by name, all with one step shape (do-mpc style: one ``step`` per method).

``make_method(name, cfg)`` builds a :class:`LandingMethod` whose ``step(state, uav, ref, prediction,
landing_enabled, t_s)`` returns a :class:`ControlOutput` with the next state inside.
``prediction_horizon_s`` says how far ahead the prediction passed in must reach.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

from companion.config.sections.control import ControlConfig
from companion.core.control.baselines import planner_step, standard_step
from companion.core.control.errors import UnknownMethodError
from companion.core.control.mpc import mpc_ne_step
from companion.core.control.records import ControllerState, ControlOutput, ControlReference
from companion.core.control.tracker import MpcSetup, build_setup
from companion.core.records import DeckPrediction, UavState

__all__ = ["METHOD_NAMES", "LandingMethod", "StepFn", "make_method"]

METHOD_NAMES = ("mpc-ne", "standard", "shrinking-horizon", "oracle")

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


def make_method(name: str, cfg: ControlConfig, setup: MpcSetup | None = None) -> LandingMethod:
    """The method called ``name`` (one of :data:`METHOD_NAMES`) for ``cfg``; ``setup`` may be shared."""
    setup = setup if setup is not None else build_setup(cfg)
    mpc_horizon_s = cfg.horizon_steps * cfg.dt_pred_s
    if name == "mpc-ne":
        return LandingMethod(name=name, setup=setup, step_fn=mpc_ne_step, prediction_horizon_s=mpc_horizon_s)
    if name == "standard":
        return LandingMethod(
            name=name, setup=setup, step_fn=standard_step, prediction_horizon_s=mpc_horizon_s
        )
    if name == "shrinking-horizon":
        horizon = max(cfg.planner_horizon_s, mpc_horizon_s)
        return LandingMethod(
            name=name,
            setup=setup,
            step_fn=partial(planner_step, horizon_s=horizon),
            prediction_horizon_s=horizon,
        )
    if name == "oracle":
        horizon = max(cfg.oracle_horizon_s, mpc_horizon_s)
        return LandingMethod(
            name=name,
            setup=setup,
            step_fn=partial(planner_step, horizon_s=horizon),
            prediction_horizon_s=horizon,
        )
    raise UnknownMethodError(f"unknown landing method {name!r}; known: {', '.join(METHOD_NAMES)}")
