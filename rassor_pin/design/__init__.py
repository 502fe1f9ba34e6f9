"""Experiment design: trajectories that identify the payload masses from the start.

One pipeline for every robot (:func:`design_excitation`; steps and modules:
:mod:`rassor_pin.design.pipeline`). Stands on model, dynamics, control (trajectories, the ICL
window) and estimation (the payload fit); never on the controller or :mod:`rassor_pin.sim`.
"""

from __future__ import annotations

from .excitation import Excitation, excitation, mass_sigmas
from .limits import (
    DEFAULT_MAX_ACCEL,
    DEFAULT_USAGE,
    DesignLimits,
    LimitReport,
    LinearBand,
    check_limits,
    design_limits,
    paper_bands,
)
from .pipeline import DesignResult, DesignSettings, design_excitation
from .problem import CosineSeries
from .response import PayloadResponse

__all__ = [
    "DEFAULT_MAX_ACCEL",
    "DEFAULT_USAGE",
    "CosineSeries",
    "DesignLimits",
    "DesignResult",
    "DesignSettings",
    "Excitation",
    "LimitReport",
    "LinearBand",
    "PayloadResponse",
    "check_limits",
    "design_excitation",
    "design_limits",
    "excitation",
    "mass_sigmas",
    "paper_bands",
]
