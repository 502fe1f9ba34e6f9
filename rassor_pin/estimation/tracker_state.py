"""The information form of the online tracker: H z = g over the live segment variables and the
shared parameters, with variables added, windows folded in, and old variables marginalized.

z = [each live segment variable's payload coordinates (in creation order) …, friction f (2N),
nuisance β]. A block of windows' normal equations (S, b over x = [θ; β], its Σ 𝒯ᵀ𝒯 and rows),
taken while the variables ``current`` are each link's segment, maps through x = M z + c̄:

    H += Mᵀ S M,   g += Mᵀ (b − S c̄),   const += tss − 2 c̄ᵀ b + c̄ᵀ S c̄,

so that RSS(z) = const − 2 gᵀ z + zᵀ H z. Marginalizing a variable block c (its minimum taken)
is the Schur complement H ← H_rr − H_rc H_cc⁺ H_cr, g ← g_r − H_rc H_cc⁺ g_c,
const ← const − g_cᵀ H_cc⁺ g_c: exact for the quadratic.

A Gaussian prior on the shared parameters (:mod:`rassor_pin.estimation.prior`, precision Λ,
mean μ) enters the solve as n σ_T² Λ added to their block of H and n σ_T² Λ μ to g (the data's
information is H / (n σ_T²)), σ_T² the data's residual variance of the previous solve; each live
segment's shape prior likewise to its block (a marginalized segment's is not kept).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .payload_model import PayloadModel
from .physical import RCOND
from .prior import SharedPrior

__all__ = ["IDENTIFIABLE_TOL", "Information", "Solution"]

IDENTIFIABLE_TOL = 1e-6
"""A segment's mass is identified when its (scaled) mass direction has less than this fraction
outside the range of H (0 when the data determine it, 1 when they do not touch it)."""


@dataclass
class _Var:
    link: int
    start: int  # first column in z


@dataclass(frozen=True, eq=False)
class Solution:
    """z = H⁺ g and its covariance n σ_T² H⁺, with which masses are identified."""

    z: np.ndarray
    cov: np.ndarray
    identified: np.ndarray  # orthonormal basis of H's range, scaled coordinates (n, rank)
    scale: np.ndarray  # the Jacobi scales d (scaled coordinate w = d z)
    var_T: float
    reason: str
    owner: Information

    def _row(self, var: int) -> np.ndarray | None:
        """J with the variable's mass = J z, if the data determine it."""
        info = self.owner
        if self.reason or var not in info.vars:
            return None
        v = info.vars[var]
        J = np.zeros(info.size)
        row = info.model.bases[v.link].mass_row
        J[v.start : v.start + row.size] = row
        return J if _in_range(J, self.identified, self.scale) else None

    def mass(self, var: int) -> tuple[float, float]:
        """(kg, σ) of a variable's payload mass (NaN, NaN when not identified)."""
        J = self._row(var)
        if J is None:
            return math.nan, math.nan
        var_m = float(J @ self.cov @ J)
        return float(J @ self.z), math.sqrt(max(var_m, 0.0)) if math.isfinite(var_m) else math.nan

    def mass_cov(self, a: int, b: int) -> float:
        """Covariance of two variables' masses [kg²] (NaN unless both are identified)."""
        Ja, Jb = self._row(a), self._row(b)
        return math.nan if Ja is None or Jb is None else float(Ja @ self.cov @ Jb)

    def x(self, current: tuple[int, ...]) -> np.ndarray | None:
        """x = M z + c̄ of the given current variables (``None`` without a solution)."""
        if self.reason:
            return None
        M, cbar = self.owner.map(current)
        return M @ self.z + cbar


def _in_range(J: np.ndarray, basis: np.ndarray, d: np.ndarray) -> bool:
    """Whether the functional J·z is determined: J / d (its scaled form) lies in the span of
    the orthonormal ``basis`` of H's scaled range."""
    if basis.size == 0 or not np.any(J) or np.any((J != 0) & (d == 0)):
        return False
    u = np.where(d > 0, J / np.where(d > 0, d, 1.0), 0.0)
    u /= np.linalg.norm(u)
    return bool(np.linalg.norm(u - basis @ (basis.T @ u)) <= IDENTIFIABLE_TOL)


class Information:
    """The tracker's information form (module doc)."""

    def __init__(self, model: PayloadModel, n_extra: int, overlap: int = 1) -> None:
        self.model = model
        self.n_extra = n_extra
        self.p = model.param.n
        self.n_shared = 2 * model.robot.nv + n_extra
        self.vars: dict[int, _Var] = {}
        self._next = 0
        self.H = np.zeros((self.n_shared, self.n_shared))
        self.g = np.zeros(self.n_shared)
        self.const = 0.0
        self.rows = 0
        self.overlap = overlap
        self.var_T = math.nan  # the data's residual variance at the last solve

    @property
    def size(self) -> int:
        return int(self.H.shape[0])

    @property
    def shared_start(self) -> int:
        return self.size - self.n_shared

    def new_variable(self, link: int) -> int:
        """A new segment variable of ``link`` (no information yet); its id."""
        r = self.model.bases[link].r
        at = self.shared_start
        self.H = np.insert(np.insert(self.H, [at] * r, 0.0, axis=0), [at] * r, 0.0, axis=1)
        self.g = np.insert(self.g, [at] * r, 0.0)
        var = self._next
        self._next += 1
        self.vars[var] = _Var(link, at)
        return var

    def map(self, current: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(M, c̄) with x = M z + c̄ while ``current`` are the links' segment variables."""
        model, p = self.model, self.p
        M = np.zeros((p + self.n_extra, self.size))
        for k, var in enumerate(current):
            v = self.vars[var]
            sl = model.payload_slice(k)
            M[:p, v.start : v.start + (sl.stop - sl.start)] = model.A[:, sl]
        s = self.shared_start
        nf = 2 * model.robot.nv
        M[:p, s : s + nf] = model.A[:, model.n_payload :]
        M[p:, s + nf :] = np.eye(self.n_extra)
        return M, np.concatenate([model.c, np.zeros(self.n_extra)])

    def increments(
        self, S: np.ndarray, b: np.ndarray, tss: float, current: tuple[int, ...]
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """One block of windows' normal equations over x in z's coordinates (module doc)."""
        M, cbar = self.map(current)
        return M.T @ S @ M, M.T @ (b - S @ cbar), tss - 2.0 * cbar @ b + cbar @ S @ cbar

    def add(
        self, S: np.ndarray, b: np.ndarray, tss: float, rows: int, current: tuple[int, ...]
    ) -> None:
        """Fold one block of windows' normal equations in (module doc)."""
        dH, dg, dc = self.increments(S, b, tss, current)
        self.H += dH
        self.g += dg
        self.const += dc
        self.rows += rows

    def marginalize(self, var: int) -> None:
        """Take the minimum over a variable's block (Schur complement); the variable is gone."""
        v = self.vars.pop(var)
        r = self.model.bases[v.link].r
        c = np.arange(v.start, v.start + r)
        keep = np.setdiff1d(np.arange(self.size), c)
        Hcc_inv = np.linalg.pinv(self.H[np.ix_(c, c)], rcond=1e-12)
        Hrc = self.H[np.ix_(keep, c)]
        self.const -= float(self.g[c] @ Hcc_inv @ self.g[c])
        self.g = self.g[keep] - Hrc @ Hcc_inv @ self.g[c]
        self.H = self.H[np.ix_(keep, keep)] - Hrc @ Hcc_inv @ Hrc.T
        for other in self.vars.values():
            if other.start > v.start:
                other.start -= r

    def solve(
        self,
        extra: tuple[tuple[np.ndarray, np.ndarray, float, int], ...] = (),
        prior: SharedPrior | None = None,
    ) -> Solution:
        """z = H⁺ g with ``extra`` (dH, dg, dconst, rows) increments added for this solve only
        and the prior (module doc); Jacobi-scaled, eigenvalues below RCOND of the largest
        dropped."""
        H, g, const, rows = self.H.copy(), self.g.copy(), self.const, self.rows
        for dH, dg, dc, r in extra:
            H += dH
            g += dg
            const += dc
            rows += r
        n = self.size
        if rows == 0:
            return Solution(
                np.zeros(n), np.zeros((n, n)), np.zeros((n, 0)), np.zeros(n), math.nan,
                "no data yet", self,
            )  # fmt: skip
        Hd, gd = H, g
        if prior is not None:
            if not math.isfinite(self.var_T):
                self._solve(H, g, const, rows, (H, g, const))
            w = self.overlap * max(self.var_T, 1e-300)
            s = self.shared_start
            H, g = H.copy(), g.copy()
            H[s:, s:] += np.diag(w * prior.precision)
            g[s:] += w * prior.precision * prior.mean
            for v in self.vars.values():
                sl = slice(v.start, v.start + self.model.bases[v.link].r)
                H[sl, sl] += w * prior.payload[v.link]
        return self._solve(H, g, const, rows, (Hd, gd, const))

    def _solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        const: float,
        rows: int,
        data: tuple[np.ndarray, np.ndarray, float],
    ) -> Solution:
        n = self.size
        d = np.sqrt(np.clip(np.diag(H), 0.0, None))
        live = d > 0
        Hs = H[np.ix_(live, live)] / np.outer(d[live], d[live])
        w, V = np.linalg.eigh(0.5 * (Hs + Hs.T))
        keep = w > RCOND * max(float(w[-1]), 1e-300)
        Vk, wk = V[:, keep], w[keep]
        pinv_s = (Vk / wk) @ Vk.T
        H_pinv = np.zeros((n, n))
        H_pinv[np.ix_(live, live)] = pinv_s / np.outer(d[live], d[live])
        z = H_pinv @ g
        basis = np.zeros((n, Vk.shape[1]))
        basis[live] = Vk
        Hd, gd, cd = data
        rss = max(cd - 2.0 * float(gd @ z) + float(z @ Hd @ z), 0.0)
        self.var_T = rss / max(rows, 1)
        cov = self.overlap * self.var_T * H_pinv
        return Solution(z, cov, basis, d, self.var_T, "", self)
