"""Simulation: plant, sensor and actuator models, the closed loop, scenarios, sweeps, baselines and
a run's figures of merit.

Stands on :mod:`rassor_pin.control` and :mod:`rassor_pin.estimation`."""
