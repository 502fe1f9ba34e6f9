"""Control: desired trajectories, the ICL window, history stack and update law, the tracking
controller (15) that a real control loop calls.

Stands on :mod:`rassor_pin.dynamics`; knows nothing of the plant."""
