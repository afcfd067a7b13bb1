"""The public single-sample estimator: closed form (``vision.closed_form``), optionally refined
(``vision.refine``). This module sits above both, so neither imports the other's caller."""

from __future__ import annotations

from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from .camera import DEFAULT_CAMERA, PinholeCamera
from .closed_form import PoseEstimate, as_lines, closed_form_estimate
from .refine import refine_closed_form


def estimate_pose_from_lines(
    lines,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    near: Pose | None = None,
    method: str = "closed_form",
) -> PoseEstimate:
    """Pose from the six edge lines (3, 2, 3), any sign, scale and edge order.

    ``near`` (e.g. the previous estimate) picks the nearest assembly mode; without it
    the working mode is returned. ``method``: ``"closed_form"`` (the paper's) or
    ``"refined"`` (closed form, then the maximum-likelihood line-to-line refinement of
    ``vision.refine``; the closed form is kept if the refinement fails, as ``reason`` says).
    Never raises for bad numbers: returns ``ok=False``.
    """
    if method != "closed_form" and method != "refined":
        raise ValueError(f'method must be "closed_form" or "refined", got {method!r}')
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    arr = as_lines(lines)
    est = closed_form_estimate(arr, cam, p, near)
    if method == "refined" and est.ok:
        return refine_closed_form(est, arr, cam, p)
    return est


__all__ = ["estimate_pose_from_lines"]
