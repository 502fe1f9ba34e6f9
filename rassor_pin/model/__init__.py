"""Robot models: loading a URDF into Pinocchio, its structure validation, URDF variants.

Stands on :mod:`rassor_pin.params` and :mod:`rassor_pin.exceptions` only."""
