"""The legs' silhouette edges extracted from a camera image (DESIGN.md section 5, noise model 4).

>>> ext = extract_leg_lines(sim.render_camera(), sim.camera)         # doctest: +SKIP
>>> est = estimate_pose_from_lines(ext.lines, sim.camera)            # doctest: +SKIP
>>> ext2 = extract_leg_lines(next_image, sim.camera, prior=est.pose) # tracking  # doctest: +SKIP

Pipeline (OpenCV + numpy, one pass per frame):

1. Without a prior, each leg's bright band is found in the image by its known
   direction (vanishing point of y_i) and labelled with its leg and side
   (:mod:`~mepam_env.vision.leg_detection`). With a prior (a Pose, whose edge
   lines ``leg_edge_lines(prior, camera, params)`` are predicted, or the last
   lines), only a band of ``+-prior_margin_px`` around each predicted line is
   read; a leg whose prediction finds no edge falls back to detection.
2. Each edge is fitted to sub-pixel accuracy (:mod:`~mepam_env.vision.edge_fit`):
   50 % crossings in the search band, a robust line, then twice the
   profile-area edge position on every pixel column (or row) along the edge and
   a total-least-squares line with residual rejection and run trimming.

Lines follow ``leg_edge_lines``: ``lines[i, j] = (a, b, c)``, ``a u + b v + c = 0``
in the camera's continuous pixel coordinates (pixel centres at +0.5),
``a^2 + b^2 = 1``, the leg on the negative side, edge 0 / edge 1 in the order of
``leg_edge_lines`` (see ``leg_detection``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from . import cap_fit as CF
from . import edge_fit as EF
from . import leg_detection as LD
from .integrity import check_extraction
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..cylinder import exact_edge_lines


@dataclass(frozen=True)
class ExtractionSettings:
    """Tuning of :func:`extract_leg_lines` (levels are 8-bit grey levels of the channel minimum).

    Attributes:
        grad_threshold: Sobel magnitude, as a fraction of a sharp 0-255 step's, for a detection vote.
        angle_tol_deg: largest angle between a voting gradient and the leg's normal direction.
        min_vote_px: smallest histogram peak (~px of edge length) for a detected edge.
        max_peaks: candidate peaks per side and leg.
        width_slack: relative slack on the workspace's band-width range.
        ambiguity_ratio: a second, disjoint band with this fraction of the best vote is ambiguous.
        detect_width_px: detection reads every ``ceil(W / detect_width_px)``-th pixel (speed).
        seed_margin_px: half-width of the search band around detected edges, per detection stride.
        prior_margin_px: half-width of the search band around lines predicted from a prior.
        profile_half_px: half-length of the fine profiles across the edge.
        in_min_level, out_max_level: plateau levels required inside (leg) and outside.
        monotone_tol_level: largest rise allowed along a profile from inside to outside.
        k_sigma, inlier_floor_px: residual rejection at ``max(k_sigma sigma_MAD, floor)``.
        coarse_floor_px: the same floor for the 50 % crossings.
        trim_samples: samples dropped at both ends of each run of inliers.
        min_points: fewest edge points for an edge to be found.
        max_rms_px: largest RMS fit residual for an edge (and a leg-end fit) to be found.
        known_direction: constrain each edge to pass through its leg's vanishing point
            (exact: the edges are parallel to y_i); False: free lines.
        free_direction_fallback: with ``known_direction``, fit a frame whose constrained fit
            failed again with free lines (a real device's legs are not the nominal ones; off by
            default, so the nominal pipeline is unchanged).
        cap_refine: refine legs whose edges are parallel to the pixel grid with their
            rounded ends (:mod:`~mepam_env.vision.cap_fit`).
        cap_min_points: fewest leg-end outline points for that refinement.
        cap_sigma_px: initial std of a leg-end outline point (then their robust spread).
        cap_reject_floor_px: floor of the 3-sigma rejection of leg-end outline points.
        cap_max_shift_px: largest change of a line by the leg-end fit (else it is discarded).
    """

    grad_threshold: float = 0.3
    angle_tol_deg: float = 12.0
    min_vote_px: float = 15.0
    max_peaks: int = 8
    width_slack: float = 0.5
    ambiguity_ratio: float = 0.7
    detect_width_px: int = 800
    seed_margin_px: float = 3.0
    prior_margin_px: float = 10.0
    profile_half_px: int = 3
    in_min_level: float = 200.0
    out_max_level: float = 100.0
    monotone_tol_level: float = 6.0
    k_sigma: float = 3.0
    inlier_floor_px: float = 0.15
    coarse_floor_px: float = 1.0
    trim_samples: int = 3
    min_points: int = 20
    max_rms_px: float = 0.5
    known_direction: bool = True
    free_direction_fallback: bool = False
    cap_refine: bool = True
    cap_min_points: int = 30
    cap_sigma_px: float = 0.1
    cap_reject_floor_px: float = 0.3
    cap_max_shift_px: float = 0.5


DEFAULT_SETTINGS = ExtractionSettings()


@dataclass(frozen=True, eq=False)
class LineExtraction:
    """Result of :func:`extract_leg_lines`.

    Attributes:
        lines: (3, 2, 3) edge lines ``[leg, edge, (a, b, c)]``; zeros where not found.
        residuals_px: (3, 2) RMS distance of the fitted edge points to their line (NaN if not
            found); for a leg refined by its rounded end, of the edge fit before that refinement.
        n_points: (3, 2) number of sub-pixel edge points in each fit (0 if not found).
        segments_px: (3, 2, 2, 2) ``[leg, edge, end, (u, v)]`` extent of the fitted points
            along their line, i.e. the visible part of the edge (NaN if not found).
        found: (3, 2) bool, edge found.
        from_prior: (3,) bool, leg searched around the prior's lines (else detected).
        cap_points: (3,) leg-end outline points of the cap refinement (0: not refined).
        ok: all six edges found.
        reason: ``"ok"`` or, per failed edge, why (``"leg 2 edge 1: ..."``, "; "-joined).
    """

    lines: np.ndarray
    residuals_px: np.ndarray
    n_points: np.ndarray
    segments_px: np.ndarray
    found: np.ndarray
    from_prior: np.ndarray
    cap_points: np.ndarray
    ok: bool
    reason: str


def _check_image(image, camera: PinholeCamera) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError(f"image must be a uint8 numpy array, got {type(image).__name__} "
                         f"{getattr(image, 'dtype', '')}".rstrip())
    shape = (camera.height_px, camera.width_px)
    if image.shape not in (shape, shape + (3,)):
        raise ValueError(f"image must have shape {shape} or {shape + (3,)} (the camera's size), got {image.shape}")
    return image


def _prior_lines(prior, camera: PinholeCamera, params: MEPaMParams) -> np.ndarray | None:
    if prior is None:
        return None
    if isinstance(prior, Pose):
        return exact_edge_lines(prior, camera, params)  # = leg_edge_lines(prior, camera, params)
    if isinstance(prior, LineExtraction):
        return np.where(prior.found[..., None], prior.lines, 0.0)
    arr = np.asarray(prior, dtype=float)
    if arr.shape != (3, 2, 3):
        raise ValueError(f"prior must be a Pose, a LineExtraction or lines of shape (3, 2, 3), got {arr.shape}")
    return arr


def _canonical_pair(pair: np.ndarray, v: np.ndarray, camera: PinholeCamera) -> np.ndarray | None:
    """A leg's two prior lines in extraction order and orientation (any sign/order in), or None."""
    if not np.all(np.isfinite(pair)):
        return None
    nrm = np.hypot(pair[:, 0], pair[:, 1])
    if np.any(nrm <= 1e-12):
        return None
    s = [LD.line_index(pair[k], v, camera) for k in range(2)]
    if abs(s[1] - s[0]) < 1.0:
        return None
    lo, hi = (0, 1) if s[0] < s[1] else (1, 0)
    return LD.edge_pair_lines(s[lo], s[hi], v, camera)


def extract_leg_lines(
    image,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    prior=None,
    settings: ExtractionSettings | None = None,
) -> LineExtraction:
    """Sub-pixel silhouette edges of the three legs in a leg-camera image.

    Args:
        image: uint8 (H, W, 3) RGB (as ``MEPaMSim.render_camera`` returns) or (H, W)
            grey image of the camera's size.
        camera: the camera that took it (default: the paper's).
        params: device parameters (leg radius, leg directions; default: the paper's).
        prior: None (search the whole image), a Pose (e.g. the last estimate), the
            last lines (3, 2, 3) in any sign and edge order, or the last LineExtraction.
        settings: :class:`ExtractionSettings` (default :data:`DEFAULT_SETTINGS`).

    Raises:
        ValueError: ``image`` not uint8 or not of the camera's size; a malformed ``prior``.
    Missing, occluded or ambiguous edges never raise: they give ``ok=False`` and a reason.

    With ``known_direction`` and ``free_direction_fallback`` (off by default; the env turns it on for
    a device with declared errors) a frame whose constrained fit fails is fitted again with free
    lines: a real device's leg directions are not the nominal ones (0.05 deg for ``typical``,
    DESIGN.md 7), so edges forced through the nominal vanishing point can miss. The free lines pass
    the same integrity checks (their direction within 1 deg of it).
    """
    st = settings or DEFAULT_SETTINGS
    ext = _extract(image, camera, params, prior, st)
    if ext.ok or not (st.known_direction and st.free_direction_fallback):
        return ext
    free = _extract(image, camera, params, prior, replace(st, known_direction=False))
    return free if free.ok else ext


def _extract(image, camera, params, prior, st: ExtractionSettings) -> LineExtraction:
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    img = EF.as_channels(_check_image(image, cam))
    stride = max(1, math.ceil(cam.width_px / st.detect_width_px))
    predicted = _prior_lines(prior, cam, p)
    vps = LD.vanishing_points(cam, p)
    vp_args = [(v, LD.is_parallel(v, cam)) if st.known_direction else (None, False) for v in vps]
    lines = np.zeros((3, 2, 3))
    res = np.full((3, 2), np.nan)
    npts = np.zeros((3, 2), dtype=np.int64)
    segs = np.full((3, 2, 2, 2), np.nan)
    found = np.zeros((3, 2), dtype=bool)
    from_prior = np.zeros(3, dtype=bool)
    reasons: list[str] = []
    votes = None

    for i in range(3):
        fits = None
        prior_note = ""
        if predicted is not None:
            seeds = _canonical_pair(predicted[i], vps[i], cam)
            if seeds is None:
                prior_note = "prior lines unusable; "
            else:
                fits = [EF.fit_edge(img, seeds[j], st.prior_margin_px, st, *vp_args[i]) for j in range(2)]
                from_prior[i] = all(f[0] is not None for f in fits)
                if not from_prior[i]:
                    prior_note = "no edge near the prior's lines; "
        if not from_prior[i]:
            if votes is None:
                votes = LD.GradientVotes(img, st.grad_threshold, stride)
            band, why = LD.detect_band(votes, vps[i], cam, LD.band_width_bounds_px(cam, p)[i], st)
            if band is None:
                reasons.append(f"leg {i + 1}: {prior_note}{why}")
                continue
            seeds = LD.edge_pair_lines(band[0], band[1], vps[i], cam)
            fits = [EF.fit_edge(img, seeds[j], st.seed_margin_px * stride, st, *vp_args[i]) for j in range(2)]
        for j, (fit, why) in enumerate(fits):
            if fit is None:
                reasons.append(f"leg {i + 1} edge {j}: {why}")
                continue
            lines[i, j], res[i, j], npts[i, j], segs[i, j] = fit
            found[i, j] = True
    caps = np.zeros(3, dtype=np.int64)
    for i in range(3):
        if st.cap_refine and found[i].all() and all(CF.is_axis_parallel(segs[i, j]) for j in range(2)):
            refined, n_cap = CF.refine_leg_with_caps(img, cam, p, i, lines[i], segs[i], st)
            if refined is not None:
                lines[i], caps[i] = refined, n_cap
    ok = bool(found.all())
    if ok:  # the bands must have the geometry of the legs (flips, mirrors, painted frames: extraction.integrity)
        ok, why = check_extraction(lines, segs, cam, p)
        reasons.append(why)
    return LineExtraction(lines, res, npts, segs, found, from_prior, caps, ok, "ok" if ok else "; ".join(reasons))


def line_distance_px(line, reference, points) -> np.ndarray:
    """Distance (px) from ``points`` (N, 2) of ``line`` to ``reference`` (unsigned lines, a^2 + b^2 = 1).

    The extracted-vs-exact line error at the ends of the visible segment.
    """
    ref = np.asarray(reference, dtype=float)
    ref = ref / math.hypot(ref[0], ref[1])
    ln = np.asarray(line, dtype=float)
    pts = np.asarray(points, dtype=float)
    foot = pts - (pts @ ln[:2] + ln[2])[:, None] * ln[None, :2]  # points moved onto ``line``
    return np.abs(foot @ ref[:2] + ref[2])
