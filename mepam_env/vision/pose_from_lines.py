"""The public single-sample estimator: closed form (``vision.closed_form``), optionally refined
(``vision.refine``). This module sits above both, so neither imports the other's caller."""

from __future__ import annotations

from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from .camera import DEFAULT_CAMERA, PinholeCamera
from .closed_form import DEFAULT_LINE_SIGMA_PX, PoseEstimate, as_lines, check_line_sigma, closed_form_estimate
from .refine import refine_closed_form


def estimate_pose_from_lines(
    lines,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    near: Pose | None = None,
    method: str = "closed_form",
    line_sigma_px: float | None = DEFAULT_LINE_SIGMA_PX,
) -> PoseEstimate:
    """Pose from the six edge lines (3, 2, 3), any sign, scale and edge order.

    ``near`` (e.g. the previous estimate) picks the nearest assembly mode; without it
    the working mode is returned. ``method``: ``"closed_form"`` (the paper's) or
    ``"refined"`` (closed form, then the maximum-likelihood line-to-line refinement of
    ``vision.refine``; the closed form is kept if the refinement fails, as ``reason`` says).
    ``line_sigma_px``: std (px) of a measured line's offset at the ends of the leg's visible
    edge, the noise level of the integrity gate: ``ok`` is True only when the edges reprojected
    from the estimate match the lines (chi2 = sum of squared end-point distances / sigma^2 at
    most the chi-square quantile 1 - 1e-4) and the mode has the platform normal up; otherwise
    ``ok=False`` and ``reason`` says why. The default 0.5 px covers the "none", "paper" and
    gaussian <= 1 px models (``vision.closed_form.line_sigma_for_noise`` for others); None turns
    the gate off. Never raises for bad numbers: returns ``ok=False``.

    Raises:
        ValueError: bad ``method``, ``line_sigma_px``, ``camera``, ``params`` or ``near``, or
            ``lines`` not of shape (3, 2, 3) numbers.
    """
    if method != "closed_form" and method != "refined":
        raise ValueError(f'method must be "closed_form" or "refined", got {method!r}')
    sigma = check_line_sigma(line_sigma_px)
    if camera is not None and not isinstance(camera, PinholeCamera):
        raise ValueError(f"camera must be a PinholeCamera or None, got {type(camera).__name__}")
    if params is not None and not isinstance(params, MEPaMParams):
        raise ValueError(f"params must be a MEPaMParams or None, got {type(params).__name__}")
    if near is not None and not isinstance(near, Pose):
        raise ValueError(f"near must be a Pose or None, got {type(near).__name__}")
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    arr = as_lines(lines)
    est = closed_form_estimate(arr, cam, p, near, sigma)
    if method == "refined" and est.ok:
        return refine_closed_form(est, arr, cam, p)
    return est


__all__ = ["estimate_pose_from_lines"]
