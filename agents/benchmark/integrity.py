"""``python -m agents.benchmark integrity``: corrupted inputs vs the estimate's integrity tests.

Per input kind: how many estimates come back ``ok=True`` (for clean inputs: the pass rate; its
complement is the false-alarm rate) and how many are ``ok=True`` with a pose error above
``--bad-mm`` (max over the three platform vertices B_i: position and orientation together).

Line kinds perturb the analytic lines (``leg_edge_lines``, paper noise) at scale; image kinds
corrupt MuJoCo renders (640 x 480) before ``extract_leg_lines``. Thresholds are not fitted
here: the gate is ``LineEstimator``'s chi-square test at ``line_sigma_px`` (from the noise
model) and the image checks are ``vision.extraction.integrity``'s (from the camera and the
workspace), so a new camera only needs this command re-run.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from mepam_env.kinematics import sample_workspace_poses
from mepam_env.vision import estimate_pose_from_lines, leg_edge_lines
from mepam_env.vision.camera import DEFAULT_CAMERA
from mepam_env.vision.closed_form import line_sigma_for_noise
from mepam_env.vision.cylinder import edge_segments_px
from mepam_env.vision.noise.gaussian import visible_sample_segments

from .report import markdown_table

CLEAN_NOISES = {"none": "none", "paper": "paper", "gaussian 0.3 px": ("gaussian", 0.3),
                "gaussian 1 px": ("gaussian", 1.0)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="few samples (smoke run)")
    parser.add_argument("--n-lines", type=int, default=1000, help="samples per line kind")
    parser.add_argument("--n-renders", type=int, default=40, help="rendered frames for the image kinds")
    parser.add_argument("--bad-mm", type=float, default=5.0, help="error counted as a silent wrong pose (mm)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tracked", action="store_true",
                        help="corruptions in tracked sequences of real motion, with and without the tracking gate")
    parser.add_argument("--duration-s", type=float, default=3.0, help="--tracked: seconds per profile episode")
    parser.add_argument("--passes", type=int, default=2, help="--tracked: corruption passes over the episodes")


def vertex_error_m(est, pose) -> float:
    if est.pose is None:
        return math.nan
    return float(np.max(np.linalg.norm(est.pose.vertices() - pose.vertices(), axis=1)))


def _segments(pose, cam):
    vis = visible_sample_segments(edge_segments_px(pose, cam), cam.width_px, cam.height_px)
    return [vis[2 * i: 2 * i + 2] for i in range(3)]


def _line_through(q0, q1) -> np.ndarray:
    d = q1 - q0
    n = np.array([-d[1], d[0]]) / math.hypot(*d)
    return np.array([n[0], n[1], -float(n @ q0)])


def _moved(seg, d0: float, d1: float) -> np.ndarray:
    q0, q1, _ = seg
    t = (q1 - q0) / np.linalg.norm(q1 - q0)
    n = np.array([-t[1], t[0]])
    return _line_through(q0 + d0 * n, q1 + d1 * n)


def corrupt_lines(kind: str, lines: np.ndarray, segs, rng: np.random.Generator) -> np.ndarray:
    out = lines.copy()
    i, j = int(rng.integers(3)), int(rng.integers(2))
    scale = math.exp(rng.uniform(math.log(1.0), math.log(30.0)))
    if kind == "ends, one line":  # both visible-segment ends moved independently
        out[i, j] = _moved(segs[i][j], *rng.normal(0.0, scale, 2))
    elif kind == "ends, all lines":
        for a in range(3):
            for b in range(2):
                out[a, b] = _moved(segs[a][b], *rng.normal(0.0, scale, 2))
    elif kind == "rotated line":  # about its segment's middle, 0.2-10 deg
        ang = math.radians(math.exp(rng.uniform(math.log(0.2), math.log(10.0)))) * rng.choice([-1, 1])
        q0, q1, _ = segs[i][j]
        half = 0.5 * np.linalg.norm(q1 - q0) * math.tan(ang)
        out[i, j] = _moved(segs[i][j], -half, half)
    elif kind == "parallel shift":  # keeps the direction: the lines of another pose
        d = scale * rng.choice([-1, 1])
        out[i, j] = _moved(segs[i][j], d, d)
    elif kind == "permuted legs":
        perm = [(1, 0, 2), (0, 2, 1), (2, 1, 0), (1, 2, 0), (2, 0, 1)][int(rng.integers(5))]
        out = out[list(perm)]
    elif kind == "edges swapped across legs":
        k = (i + 1 + int(rng.integers(2))) % 3
        out[i, j], out[k, j] = lines[k, j].copy(), lines[i, j].copy()
    elif kind == "missing line":
        out[i, j] = [0.0, 0.0, 0.0] if rng.random() < 0.5 else [math.nan, 1.0, 0.0]
    elif kind == "random lines":
        ang = rng.uniform(0, math.pi, (3, 2))
        out = np.stack([np.cos(ang), np.sin(ang), -rng.uniform(0, 2000, (3, 2))], axis=-1)
    else:
        raise ValueError(kind)
    return out


LINE_KINDS = ["ends, one line", "ends, all lines", "rotated line", "parallel shift", "permuted legs",
              "edges swapped across legs", "missing line", "random lines"]
IMAGE_KINDS = ["clean", "flip v (device mirror)", "flip u", "rotate 180", "leg half painted", "band painted",
               "random occluder"]


def _paint(kind: str, img: np.ndarray, pose, cam, rng) -> np.ndarray:
    out = img.copy()
    h, w = out.shape[:2]
    if kind == "flip v (device mirror)":
        return np.ascontiguousarray(out[::-1])
    if kind == "flip u":
        return np.ascontiguousarray(out[:, ::-1])
    if kind == "rotate 180":
        return np.ascontiguousarray(out[::-1, ::-1])
    if kind in ("leg half painted", "band painted"):
        segs = _segments(pose, cam)
        i = int(rng.integers(3))
        q0, q1, _ = segs[i][0]
        p0, p1, _ = segs[i][1]
        frac = rng.uniform(0.5, 0.8) if kind == "leg half painted" else rng.uniform(0.1, 0.3)
        a = rng.uniform(0.0, 1.0 - frac)
        import cv2

        quad = np.array([q0 + a * (q1 - q0), q0 + (a + frac) * (q1 - q0), p0 + (a + frac) * (p1 - p0),
                         p0 + a * (p1 - p0)])
        c = quad.mean(axis=0)
        quad = c + 1.4 * (quad - c)  # cover the band's edges
        cv2.fillConvexPoly(out, np.round(quad).astype(np.int32), (0, 0, 0))
        return out
    if kind == "random occluder":
        x0, y0 = int(rng.integers(w)), int(rng.integers(h))
        out[y0: y0 + int(rng.integers(20, h // 2)), x0: x0 + int(rng.integers(20, w // 2))] = 0
        return out
    return out


def _row(kind: str, oks: list[bool], errs: list[float], bad_m: float) -> list:
    n = len(oks)
    ok = np.asarray(oks, bool)
    err = np.asarray(errs, float)
    silent = int(np.sum(ok & (np.nan_to_num(err, nan=0.0) > bad_m)))
    med = np.nanmedian(np.where(ok, err, np.nan)) if ok.any() else math.nan
    p999 = np.nanpercentile(np.where(ok, err, np.nan), 99.9) if ok.any() else math.nan
    return [kind, n, f"{100.0 * ok.mean():.2f} %", silent, f"{100.0 * silent / max(n, 1):.3f} %",
            "n/a" if not math.isfinite(med) else f"{med * 1e3:.3f}",
            "n/a" if not math.isfinite(p999) else f"{p999 * 1e3:.3f}"]


def run(args: argparse.Namespace) -> int:
    if args.n_lines < 1 or args.n_renders < 0 or not args.bad_mm > 0:
        raise SystemExit("error: --n-lines must be >= 1, --n-renders >= 0 and --bad-mm > 0")
    if args.tracked:
        if not (args.duration_s > 0 and args.passes >= 1):
            raise SystemExit("error: --duration-s must be > 0 and --passes >= 1")
        from .integrity_tracked import run_tracked

        return run_tracked(args, LINE_KINDS, corrupt_lines, _segments, IMAGE_KINDS, _paint, CLEAN_NOISES)
    n_lines = 100 if args.quick else args.n_lines
    n_renders = 4 if args.quick else args.n_renders
    bad_m = args.bad_mm * 1e-3
    rng = np.random.default_rng(args.seed)
    cam = DEFAULT_CAMERA
    t0 = time.perf_counter()
    poses = sample_workspace_poses(rng, n_lines)
    headers = ["input", "N", "ok=True", f"ok with err > {args.bad_mm:g} mm", "rate", "median err ok (mm)",
               "p99.9 err ok (mm)"]
    rows = []
    for name, noise in CLEAN_NOISES.items():
        oks, errs = [], []
        for pose in poses:
            est = estimate_pose_from_lines(leg_edge_lines(pose, cam, noise=noise, rng=rng), cam,
                                           line_sigma_px=line_sigma_for_noise(noise))
            oks.append(est.ok)
            errs.append(vertex_error_m(est, pose))
        rows.append(_row(f"clean lines, {name}", oks, errs, bad_m))
    total = 0
    for kind in LINE_KINDS:
        oks, errs = [], []
        for pose in poses:
            lines = leg_edge_lines(pose, cam, noise="paper")
            est = estimate_pose_from_lines(corrupt_lines(kind, lines, _segments(pose, cam), rng), cam)
            oks.append(est.ok)
            errs.append(vertex_error_m(est, pose))
        total += len(oks)
        rows.append(_row(f"lines: {kind}", oks, errs, bad_m))
    if n_renders:
        from mepam_env.sim import MEPaMSim
        from mepam_env.vision import extract_leg_lines

        icam = cam.scaled(640, 480)
        res = {k: ([], []) for k in IMAGE_KINDS}
        with MEPaMSim() as sim:
            for pose in sample_workspace_poses(rng, n_renders):
                sim.set_pose(pose)
                img = sim.render_camera(640, 480)
                for kind in IMAGE_KINDS:
                    ext = extract_leg_lines(_paint(kind, img, pose, icam, rng), icam)
                    est = estimate_pose_from_lines(ext.lines, icam) if ext.ok else None
                    ok = bool(est is not None and est.ok)
                    res[kind][0].append(ok)
                    res[kind][1].append(vertex_error_m(est, pose) if ok else math.nan)
        for kind in IMAGE_KINDS:
            total += len(res[kind][0]) if kind != "clean" else 0
            rows.append(_row(f"image: {kind}", *res[kind], bad_m))
    print(f"Integrity of estimates ({total} corrupted inputs; {time.perf_counter() - t0:.0f} s); "
          f"gate: chi2 of the segment-end distances at line_sigma_px (default 0.5 px), alpha 1e-4")
    print(markdown_table(headers, rows))
    return 0
