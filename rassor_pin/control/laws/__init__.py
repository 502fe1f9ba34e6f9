"""Online update laws for θ̂, side by side: the paper's ICL (26) and the usual alternatives,
one per module, all fed the same integral windows (𝒴, 𝒯) and history stack
(:mod:`rassor_pin.control.icl`).

* ``icl`` — the paper's law (26), run inside the controller's compiled step (no object here);
* ``drem`` — dynamic regressor extension and mixing with finite-time convergence
  (:mod:`.drem`);
* ``rls`` — recursive least squares with exponential forgetting (:mod:`.rls`);
* ``kalman`` — a Kalman filter on a random-walk θ (filterpy, :mod:`.kalman`).

:func:`make_law` builds the law a :class:`~rassor_pin.control.gains.Gains` names.
"""

from __future__ import annotations

import numpy as np

from ..icl import ICLEstimator
from .base import UpdateLaw

__all__ = ["LAW_NAMES", "UpdateLaw", "make_law"]

LAW_NAMES = ("icl", "drem", "rls", "kalman")
"""The update laws by name (``icl``: the paper's, the default)."""


def make_law(name: str, estimator: ICLEstimator, gamma: np.ndarray) -> UpdateLaw | None:
    """The law ``name`` on an estimator's window and stack (``None`` for ``icl``: the compiled
    step is the law); ``gamma`` (Γ, p×p) sets its initial gain or covariance.

    Raises:
        ValueError: an unknown name.
    """
    from . import drem, kalman, rls

    laws: dict[str, type[UpdateLaw]] = {
        "drem": drem.DREMLaw,
        "rls": rls.RLSLaw,
        "kalman": kalman.KalmanLaw,
    }
    if name not in LAW_NAMES:
        raise ValueError(f"law {name!r} is not one of {LAW_NAMES}")
    return laws[name](estimator, gamma) if name != "icl" else None
