"""Estimation: the history-stack data, its offline rebuild, the payload-mass estimators and the
estimate from a measured log.

Stands on :mod:`rassor_pin.params`, :mod:`rassor_pin.dynamics` and :mod:`rassor_pin.control.icl`;
never on the controller or :mod:`rassor_pin.sim`."""
