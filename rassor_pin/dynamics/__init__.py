"""Dynamics in θ: the paper's closed forms (eqs 2–7, 14, 23, 24) and Pinocchio's regressors mapped
to θ, with their compiled kernels.

Stands on :mod:`rassor_pin.model` and :mod:`rassor_pin.params`."""
