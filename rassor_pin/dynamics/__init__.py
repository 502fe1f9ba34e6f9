"""Dynamics in θ: the paper's closed forms and Pinocchio's regressors mapped to any robot's
parameter columns, with their compiled kernels. Stands on :mod:`rassor_pin.model`."""
