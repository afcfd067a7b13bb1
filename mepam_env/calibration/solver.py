"""Leg-by-leg identification of the leg chain by nonlinear least squares (DESIGN.md section 7).

Leg i's model point A_i(p_i, q) must lie on the observed axis of leg i and the model's link
direction y_i(p_i) must be the observed one. Residuals per pose (6)::

    (I - u u^T) (A_i(p, q) - D)        (m; 3 rows of rank 2)
    lever_m * (y_i(p) - u)             (rad scaled to m by ``lever_m``; rank 2)

Gauss-Newton with the analytic Jacobian of :mod:`.leg_model` (checked against finite differences in
the tests), on the column-scaled Jacobian (:data:`~.leg_model.SCALES`) through its SVD, truncated
at the numerical rank: directions the data do not determine are not moved from the nominal start
(a minimum-norm, i.e. regularised-toward-nominal, update), and the result says so. The rank and
the condition number are those of the scaled Jacobian at the solution; standard errors come from
``s^2 (J^T J)^+`` with ``s^2`` the residual variance (``inf`` for a parameter in the null space).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .leg_model import FREE, N_PARAMS, PARAM_NAMES, SCALES, leg_jacobian

RANK_TOL = 1e-4
"""Singular values below ``RANK_TOL * s_max`` of the scaled Jacobian count as zero (the free
parameters' smallest is ~2e-3 of the largest with 20-50 workspace poses; ``r``'s, exactly 0 for
exact lines, stays below 1e-5 with the paper's noise)."""
MIN_POSES = 6
"""Fewer static poses than this cannot identify the 10 free parameters of a leg (6 residuals per
pose but only 2 independent in A_i, plus the 2 direction components shared by every pose)."""
LEVER_M = 0.2
"""Weight of the direction residual (m per rad: the camera-to-leg distance)."""


@dataclass(frozen=True)
class LegFit:
    """Identification of one leg.

    Attributes:
        params: (11,) identified vector (:data:`~.leg_model.PARAM_NAMES`; the fixed ones nominal).
        std_errors: (11,) standard errors (0 for a fixed parameter, inf for an unidentifiable one).
        identifiable: (11,) bool, the parameter is determined by the data.
        rank: numerical rank of the scaled Jacobian of the free parameters (10 when every one is).
        rank_all: the same with every parameter free (the free ones plus ``r``: 10 means ``r``
            is, as expected, in the null space).
        condition: condition number of the scaled free-parameter Jacobian (inf if rank-deficient).
        rms_m: RMS residual at the solution (m).
        iterations: Gauss-Newton iterations; converged: step below 1e-13 of the scales.
    """

    params: np.ndarray
    std_errors: np.ndarray
    identifiable: np.ndarray
    rank: int
    rank_all: int
    condition: float
    rms_m: float
    iterations: int
    converged: bool

    @property
    def ok(self) -> bool:
        """Every free parameter identified and the solve converged."""
        return bool(self.converged and self.rank == len(FREE))

    def table(self) -> list[tuple[str, float, float, bool]]:
        return [(n, float(v), float(s), bool(k)) for n, v, s, k in
                zip(PARAM_NAMES, self.params, self.std_errors, self.identifiable)]


def residuals_and_jacobian(p, q_ab, d_obs, u_obs, lever_m: float = LEVER_M):
    """Stacked residuals (6N,) and their Jacobian (6N, 11) for one leg (module docstring)."""
    a, y, ja, jy = leg_jacobian(p, q_ab)
    u = np.asarray(u_obs, dtype=np.float64)
    proj = np.eye(3)[None] - u[:, :, None] * u[:, None, :]
    e = np.einsum("nij,nj->ni", proj, a - d_obs)
    je = np.einsum("nij,njk->nik", proj, ja)
    s = np.sign(np.einsum("ij,j->i", u, y))[:, None]  # an observed axis may point either way
    ed = lever_m * (y[None, :] - s * u)
    jd = lever_m * np.broadcast_to(jy, (len(u), 3, N_PARAMS))
    r = np.concatenate([e, ed], axis=1).reshape(-1)
    j = np.concatenate([je, jd], axis=1).reshape(-1, N_PARAMS)
    return r, j


def _svd_rank(js: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    u, s, vt = np.linalg.svd(js, full_matrices=False)
    rank = int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0.0 else 0
    return u, s, vt, rank


def fit_leg(p0, q_ab, d_obs, u_obs, max_iterations: int = 30, lever_m: float = LEVER_M) -> LegFit:
    """Identify one leg from its readings ``q_ab`` (N, 2) and observed axes (N, 3) x 2 starting from
    the nominal vector ``p0`` (11,). Never raises on bad data and never returns NaN: too few or
    degenerate poses give ``ok=False`` with the unidentifiable parameters left at ``p0``."""
    p0 = np.asarray(p0, dtype=np.float64).copy()
    if p0.shape != (N_PARAMS,) or not np.all(np.isfinite(p0)):
        raise ValueError(f"fit_leg: p0 must be {N_PARAMS} finite values ({', '.join(PARAM_NAMES)}), got shape "
                         f"{p0.shape}")
    free = np.array(FREE)
    q_ab = np.asarray(q_ab, dtype=np.float64)
    n = len(q_ab)
    for name, v, cols in (("q_ab", q_ab, 2), ("d_obs", np.asarray(d_obs), 3), ("u_obs", np.asarray(u_obs), 3)):
        if v.shape != (n, cols):
            raise ValueError(f"fit_leg: {name} must have shape ({n}, {cols}), got {v.shape}")
    if n == 0:
        inf = np.full(N_PARAMS, math.inf)
        inf[[i for i in range(N_PARAMS) if i not in FREE]] = 0.0
        return LegFit(p0, inf, np.zeros(N_PARAMS, bool), 0, 0, math.inf, 0.0, 0, False)
    p = p0.copy()
    scales = SCALES[free]
    converged, it = False, 0
    r, j = residuals_and_jacobian(p, q_ab, d_obs, u_obs, lever_m)
    cost = float(r @ r)
    for it in range(1, max_iterations + 1):
        js = j[:, free] * scales
        u, s, vt, rank = _svd_rank(js)
        if rank == 0:
            break
        step = -(vt[:rank].T @ ((u[:, :rank].T @ r) / s[:rank])) * scales
        lam = 1.0
        while True:  # step halving: never accept an increase of the cost
            trial = p.copy()
            trial[free] += lam * step
            r_t, j_t = residuals_and_jacobian(trial, q_ab, d_obs, u_obs, lever_m)
            c_t = float(r_t @ r_t)
            if np.isfinite(c_t) and c_t <= cost:
                break
            lam *= 0.5
            if lam < 1e-6:
                break
        if lam < 1e-6:  # no decrease along the Gauss-Newton step: at the minimum up to rounding / noise
            converged = bool(np.max(np.abs(step) / scales) < 1e-3)
            break
        small = np.max(np.abs(lam * step) / scales)
        p, r, j, cost = trial, r_t, j_t, c_t
        if small < 1e-10:
            converged = True
            break
    js = j[:, free] * scales
    u, s, vt, rank = _svd_rank(js)
    _, s_all, _, rank_all = _svd_rank(j * SCALES)
    dof = max(len(r) - rank - 2 * n, 1)  # 6 rows per pose carry 4 independent residuals
    s2 = cost / dof
    std = np.zeros(N_PARAMS)
    ident = np.zeros(N_PARAMS, bool)
    if rank:
        cov_scaled = (vt[:rank].T / s[:rank] ** 2) @ vt[:rank]
        null = vt[rank:]
        for k, col in enumerate(free):
            in_null = null.shape[0] > 0 and np.linalg.norm(null[:, k]) > 1e-3
            ident[col] = not in_null
            std[col] = math.sqrt(max(s2 * cov_scaled[k, k], 0.0)) * scales[k] if not in_null else math.inf
    else:
        std[free] = math.inf
    cond = float(s[0] / s[-1]) if rank == len(free) and s[-1] > 0.0 else math.inf
    rms = math.sqrt(cost / max(len(r), 1))
    return LegFit(p, std, ident, rank, rank_all, cond, rms, it, converged)
