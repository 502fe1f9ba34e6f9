"""Figures (matplotlib) and meshcat scenes, viewers, HTML export and snapshots of any robot.

Importing this package loads nothing heavy: matplotlib and meshcat load with the modules that
use them (:mod:`rassor_pin.viz.plots` and :mod:`rassor_pin.viz.visualization`).
"""
