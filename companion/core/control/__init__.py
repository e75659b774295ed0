"""UAV model, MPC-NE objective and gradient, solver, baselines."""
