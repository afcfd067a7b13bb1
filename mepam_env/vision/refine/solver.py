"""Maximum-likelihood refinement of the platform pose from the six silhouette edges.

The closed loops make the pose the only unknown: it fixes the vertices B_i, hence
the leg axes ``B_i + t y_i`` (known directions y_i, known radius R), hence the two
edges of each leg (eqs 7, 8) and their pixel lines (eq. 6). Levenberg-Marquardt
over the pose, started from the closed-form estimate, minimises one of:

* ``"points"``: the perpendicular pixel distance of every observed edge point to
  its predicted edge line. For i.i.d. N(0, sigma^2) noise on the points' u and v
  this is the exact maximum-likelihood problem (each point's place along its edge
  is a nuisance parameter, profiled out);
* ``"lines"``: for observed lines of any sign and scale, the signed distances to
  the predicted line of the two points where each observed line crosses the
  image border (equal weights: a fitted line carries no point count).

Both costs are quadratic forms in the predicted lines, compressed per edge to 3x3
weights (:class:`EdgeObservations`), so an iteration costs the same for 6 lines
or 10,000 points; the Jacobian is analytic (``_refine_kernels``). Edge order
within a leg is unknown and matched at the start pose. Perturbation and
covariance parametrisation: ``theta = (dp, w)`` in F0, ``B_1 <- B_1 + dp``,
``R <- Exp(w) R``; covariance ``sigma^2 (J^T J)^{-1}`` (m, rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..closed_form.results import PoseEstimate
from . import _refine_kernels as RK
from .model import camera_arrays, geometry
from .observations import EdgeObservations, as_observations

_INF_COV = np.diag(np.full(6, np.inf))
_INF_COV.setflags(write=False)


def predicted_edge_lines(pose: Pose, camera: PinholeCamera | None = None,
                         params: MEPaMParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Predicted lines (3, 2, 3), a^2 + b^2 = 1, edges in ``edge_normals`` order, and their
    analytic derivatives (3, 2, 3, 6) w.r.t. ``theta = (dp, w)``."""
    cam, p = camera or DEFAULT_CAMERA, params or DEFAULT_PARAMS
    kinv, rot_cw, t_cw = camera_arrays(cam)
    lines, jac = np.empty((3, 2, 3)), np.empty((3, 2, 3, 6))
    if not RK.edge_lines(pose.position, pose.rotation, geometry(p), kinv, rot_cw, t_cw, lines, jac, True):
        raise ValueError("camera centre inside a leg's cylinder: no silhouette edges")
    return lines, jac


# ---- refinement ----------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RefinedEstimate:
    """Result of :func:`refine_pose`.

    Attributes:
        pose: refined Pose (the start pose when nothing better was found; never NaN).
        covariance: (6, 6) ``sigma^2 (J^T J)^{-1}`` of ``(dp of B_1 m, rotation vector rad)``,
            F0; infinite diagonal when the pose is unobservable.
        residual_rms_px: ``sqrt(cost / n_residuals)``.
        iterations: Levenberg-Marquardt iterations.
        converged: the step fell below ``xtol``.
        ok: the pose and covariance are usable (observable problem, valid edges).
        reason: "ok" or what went wrong.
        sigma_px: noise level used for the covariance (given, or estimated from the residuals).
    """

    pose: Pose
    covariance: np.ndarray
    residual_rms_px: float
    iterations: int
    converged: bool
    ok: bool
    reason: str
    sigma_px: float


def _run(pose: Pose, obs: EdgeObservations, cam: PinholeCamera, p: MEPaMParams, max_iterations: int, xtol: float):
    kinv, rot_cw, t_cw = camera_arrays(cam)
    pos, rot = np.empty(3), np.empty((3, 3))
    jtj, cov, info = np.empty((6, 6)), np.empty((6, 6)), np.empty(2)
    status = RK.refine(obs.weights, pose.position, pose.rotation, geometry(p), kinv, rot_cw, t_cw,
                       max_iterations, xtol, pos, rot, jtj, cov, info)
    return status, pos, rot, cov, info


def refine_pose(initial_pose: Pose, observations, camera: PinholeCamera | None = None,
                params: MEPaMParams | None = None, sigma_px: float | None = None,
                max_iterations: int = 50, xtol: float = 1e-10) -> RefinedEstimate:
    """Maximum-likelihood pose from edge observations, started from ``initial_pose``.

    Args:
        observations: :class:`EdgeObservations`, :class:`EdgePoints` (ML for gaussian
            edge-point noise), observed lines (3, 2, 3), or points ``[leg][edge]`` (n, 2).
        sigma_px: pixel noise for the covariance; None estimates it as
            ``sqrt(cost / (n_residuals - 6))``.
        xtol: convergence on the step ``|dp| / d3 + |w|``.
    """
    if not isinstance(initial_pose, Pose):
        raise ValueError(f"initial_pose must be a Pose, got {type(initial_pose).__name__}")
    if sigma_px is not None and not (isinstance(sigma_px, (int, float)) and math.isfinite(sigma_px)
                                     and sigma_px > 0.0):
        raise ValueError(f"sigma_px must be a finite number > 0 or None, got {sigma_px!r}")
    if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 1):
        raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    if not (isinstance(xtol, (int, float)) and xtol > 0.0):
        raise ValueError(f"xtol must be > 0, got {xtol!r}")
    cam, p = camera or DEFAULT_CAMERA, params or DEFAULT_PARAMS
    obs = as_observations(observations, cam)
    n = obs.n_residuals
    status, pos, rot, cov, info = _run(initial_pose, obs, cam, p, int(max_iterations), float(xtol))
    cost = float(info[1])
    if status == RK.NO_EDGES:
        return RefinedEstimate(initial_pose, _INF_COV, math.inf, 0, False, False, RK.STATUS_TEXT[status],
                               math.nan if sigma_px is None else float(sigma_px))
    pose = Pose.unchecked(pos, rot)
    rms = math.sqrt(cost / n) if n > 0 else 0.0
    sigma = float(sigma_px) if sigma_px is not None else (math.sqrt(cost / (n - 6)) if n > 6 else math.inf)
    if status == RK.SINGULAR or n <= 6 or not math.isfinite(sigma):
        return RefinedEstimate(pose, _INF_COV, rms, int(info[0]), False, False,
                               RK.STATUS_TEXT[RK.SINGULAR], sigma)
    cov *= sigma * sigma
    return RefinedEstimate(pose, cov, rms, int(info[0]), status == RK.OK, True, RK.STATUS_TEXT[status], sigma)


def refine_closed_form(est, lines: np.ndarray, camera: PinholeCamera, params: MEPaMParams):
    """``estimate_pose_from_lines(..., method="refined")``: the closed-form PoseEstimate ``est``
    refined on its own lines (line-to-line residuals); A_i and the axes' Plücker
    coordinates follow the refined pose. The closed form is kept if the refinement fails."""
    if not est.ok:
        return est
    kinv, rot_cw, t_cw = camera_arrays(camera)
    pos, rot, a, pl = np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 7))
    status = RK.refine_lines(np.ascontiguousarray(lines), float(camera.width_px), float(camera.height_px),
                             est.pose.position, est.pose.rotation, geometry(params), kinv, rot_cw, t_cw,
                             pos, rot, a, pl)
    if status == RK.NO_EDGES or status == RK.SINGULAR:
        return PoseEstimate(est.pose, est.points, est.plucker, True, "ok (closed form; refinement failed: "
                            + RK.STATUS_TEXT[status] + ")", est.n_modes, est.mode)
    reason = "ok" if status == RK.OK else "ok (refinement " + RK.STATUS_TEXT[status] + ")"
    return PoseEstimate(Pose.unchecked(pos, rot), a, pl, True, reason, est.n_modes, est.mode)
