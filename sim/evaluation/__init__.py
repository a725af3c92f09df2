"""Closed-loop evaluation in simulation: rollouts, metrics, suites, plots and video."""
