"""Experiment design: excitation along a desired trajectory and optimised exciting trajectories.

Stands on :mod:`rassor_pin.params`, :mod:`rassor_pin.dynamics` and :mod:`rassor_pin.control`
(trajectories, the ICL window); never on the controller or :mod:`rassor_pin.sim`."""
