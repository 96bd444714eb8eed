"""Closed-loop simulation: initial states, the simulator, the verdicts on its result, figures."""
