"""``vision`` mode: edge lines extracted from MuJoCo-rendered leg-camera images, vs the paper's noise.

For ``--n-poses`` random workspace poses (``sample_workspace_poses(default_rng(--seed), n)``)
at 2048 x 1536 (the paper's camera) and 640 x 480 (``camera.scaled``):

1. Accuracy: ``MEPaMSim.set_pose`` -> ``render_camera`` -> ``extract_leg_lines`` (no prior)
   -> ``estimate_pose_from_lines``; also the extraction without the leg-end refinement and
   the paper's 1-pixel model (``leg_edge_lines(pose, noise="paper")``) on the same poses.
   Position error ``|B_1 - B_1_true|`` (m), orientation error = geodesic angle (rad).
2. Line accuracy: distance (px) of each extracted line to the exact line
   (``leg_edge_lines(pose, camera)``) at the two ends of its visible segment (the extent of
   the fitted edge points), per leg.
3. Speed, per frame: render, extraction (no prior / with the true pose as prior, as when
   tracking), estimation; total = render + tracking extraction + estimation. With OpenCV's
   default threads and with ``cv2.setNumThreads(1)``; MuJoCo renders through EGL with
   Mesa's llvmpipe (software), which uses its own threads (``LP_NUM_THREADS``): a
   subprocess measures rendering with ``LP_NUM_THREADS=1`` too.

Outputs (``--out``): ``vision.md`` (the tables, also printed), ``vision_accuracy.csv``,
``vision_lines.csv``, ``vision_speed.csv``, ``vision_poses.csv`` (per pose), and
``vision_overlay.png`` (extracted edges over a rendered frame, with a zoom on a leg end).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # read once, when mujoco is imported (by mepam_env.sim, below)

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from mepam_env.kinematics import sample_workspace_poses  # noqa: E402
from mepam_env.sim import MEPaMSim  # noqa: E402
from mepam_env.vision import (ExtractionSettings, estimate_pose_from_lines, extract_leg_lines,  # noqa: E402
                              leg_edge_lines, line_distance_px)

from ..paths import results_dir, results_help
from . import report as R  # noqa: E402

RESOLUTIONS = ((2048, 1536), (640, 480))
LEG_BGR = ((60, 60, 255), (60, 220, 60), (255, 140, 40))  # leg 1 red, 2 green, 3 blue (BGR)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=str(results_dir("vision")), help=results_help("vision"))
    parser.add_argument("--quick", action="store_true", help="10 poses and fewer timing frames (smoke run)")
    parser.add_argument("--n-poses", type=int, default=50, help="random workspace poses")
    parser.add_argument("--seed", type=int, default=0, help="seed of the pose sampler")


def _errors(est, pose) -> tuple[float, float]:
    """(position error m, geodesic angle rad) of an estimate (``Pose.error_to``); NaNs when it failed."""
    if not est.ok:
        return math.nan, math.nan
    return est.pose.error_to(pose)


# ---- 1 + 2: accuracy ------------------------------------------------------------------


def accuracy_study(sim, poses, width: int, height: int) -> dict:
    """Per-pose errors of extraction (with / without leg-end fit) and paper noise at one resolution."""
    cam = sim.camera.scaled(width, height)
    no_cap = ExtractionSettings(cap_refine=False)
    rows = []
    line_err = np.full((len(poses), 3, 2, 2), np.nan)  # pose, leg, edge, end
    for k, pose in enumerate(R.progress(poses, desc=f"accuracy {width}x{height}")):
        sim.set_pose(pose)
        img = sim.render_camera(width, height)
        ext = extract_leg_lines(img, cam)
        ext0 = extract_leg_lines(img, cam, settings=no_cap)
        exact = leg_edge_lines(pose, cam)
        paper = leg_edge_lines(pose, cam, noise="paper")
        e_img = _errors(estimate_pose_from_lines(ext.lines, cam), pose) if ext.ok else (math.nan, math.nan)
        e_img0 = _errors(estimate_pose_from_lines(ext0.lines, cam), pose) if ext0.ok else (math.nan, math.nan)
        e_pap = _errors(estimate_pose_from_lines(paper, cam), pose)
        for i in range(3):
            for j in range(2):
                if ext.found[i, j]:
                    line_err[k, i, j] = line_distance_px(ext.lines[i, j], exact[i, j], ext.segments_px[i, j])
        rows.append({"pose": k, "ok": ext.ok, "reason": ext.reason, "cap_points_leg1": int(ext.cap_points[0]),
                     "pos_err_m": e_img[0], "ori_err_rad": e_img[1], "pos_err_no_cap_m": e_img0[0],
                     "ori_err_no_cap_rad": e_img0[1], "pos_err_paper_m": e_pap[0], "ori_err_paper_rad": e_pap[1],
                     "max_line_err_px": float(np.nanmax(line_err[k])) if ext.found.any() else math.nan})
    return {"rows": rows, "line_err": line_err, "width": width, "height": height}


def _stats(x) -> tuple[float, float, int]:
    x = np.asarray([v for v in x if math.isfinite(v)])
    if not len(x):
        return math.nan, math.nan, 0
    return float(np.median(x)), float(np.percentile(x, 95)), len(x)


def accuracy_table(studies) -> tuple[list[str], list[list]]:
    headers = ["image", "lines from", "n ok", "median pos err (m)", "p95 pos err (m)", "median ori err (rad)",
               "p95 ori err (rad)", "paper / this (median pos)"]
    rows = []
    for st in studies:
        res = f"{st['width']}x{st['height']}"
        paper_med = _stats(r["pos_err_paper_m"] for r in st["rows"])[0]
        for label, kp, ko in (("extracted (leg-end fit)", "pos_err_m", "ori_err_rad"),
                              ("extracted (edges only)", "pos_err_no_cap_m", "ori_err_no_cap_rad"),
                              ("paper 1-px noise", "pos_err_paper_m", "ori_err_paper_rad")):
            p_med, p95, n = _stats(r[kp] for r in st["rows"])
            o_med, o95, _ = _stats(r[ko] for r in st["rows"])
            rows.append([res, label, f"{n}/{len(st['rows'])}", R.fmt_sci(p_med), R.fmt_sci(p95), R.fmt_sci(o_med),
                         R.fmt_sci(o95), f"{paper_med / p_med:.1f}" if p_med > 0 else "n/a"])
    return headers, rows


def line_table(studies) -> tuple[list[str], list[list]]:
    headers = ["image", "leg", "edges found", "median end err (px)", "p95 end err (px)", "max end err (px)",
               "leg-end fit used"]
    rows = []
    for st in studies:
        le = st["line_err"]
        caps = np.array([r["cap_points_leg1"] for r in st["rows"]])
        for i in range(3):
            x = le[:, i].reshape(-1)
            x = x[np.isfinite(x)]
            used = f"{int((caps > 0).sum())}/{len(caps)}" if i == 0 else "-"
            rows.append([f"{st['width']}x{st['height']}", str(i + 1), str(len(x) // 2),
                         R.fmt_sci(float(np.median(x))) if len(x) else "n/a",
                         R.fmt_sci(float(np.percentile(x, 95))) if len(x) else "n/a",
                         R.fmt_sci(float(x.max())) if len(x) else "n/a", used])
    return headers, rows


# ---- 3: speed ---------------------------------------------------------------------------


def _median_ms(fn, n: int) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts))


def speed_study(sim, poses, n_frames: int) -> list[dict]:
    out = []
    default_threads = cv2.getNumThreads()
    for width, height in RESOLUTIONS:
        cam = sim.camera.scaled(width, height)
        frames = []
        for pose in poses[:n_frames]:
            sim.set_pose(pose)
            sim.render_camera(width, height)  # warm-up (renderer creation, first frame)
            frames.append((pose, sim.render_camera(width, height)))
        render_ms = []
        for pose, _ in frames:
            sim.set_pose(pose)
            render_ms.append(_median_ms(lambda: sim.render_camera(width, height), 3))
        for threads in (default_threads, 1):
            cv2.setNumThreads(threads)
            extract_leg_lines(frames[0][1], cam)  # warm-up (JIT caches)
            det = float(np.median([_median_ms(lambda im=im: extract_leg_lines(im, cam), 3) for _, im in frames]))
            trk = float(np.median([_median_ms(lambda im=im, p=p: extract_leg_lines(im, cam, prior=p), 3)
                                   for p, im in frames]))
            lines = extract_leg_lines(frames[0][1], cam).lines
            est_us = R.median_call_time_us(estimate_pose_from_lines, lines, cam, n_batches=10)
            rnd = float(np.median(render_ms))
            total = rnd + trk + est_us * 1e-3
            out.append({"image": f"{width}x{height}", "cv2_threads": threads, "render_ms": rnd,
                        "extract_detect_ms": det, "extract_track_ms": trk, "estimate_us": est_us,
                        "total_ms": total, "fps": 1e3 / total, "fps_without_render": 1e3 / (trk + est_us * 1e-3)})
    cv2.setNumThreads(default_threads)
    return out


_RENDER_ONLY = r"""
import json, os, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
import numpy as np
from mepam_env.kinematics import sample_workspace_poses
from mepam_env.sim import MEPaMSim
sim = MEPaMSim()
out = {}
for w, h in json.loads(sys.argv[1]):
    ts = []
    for pose in sample_workspace_poses(np.random.default_rng(0), int(sys.argv[2])):
        sim.set_pose(pose)
        sim.render_camera(w, h)
        t0 = time.perf_counter(); sim.render_camera(w, h); ts.append(time.perf_counter() - t0)
    out[f"{w}x{h}"] = 1e3 * float(np.median(ts))
print(json.dumps(out))
"""


def render_single_thread_ms(n_frames: int) -> dict[str, float]:
    """Median render time (ms) per resolution with ``LP_NUM_THREADS=1`` (llvmpipe on one core)."""
    env = dict(os.environ, LP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    root = Path(__file__).resolve().parents[2]
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    try:
        res = subprocess.run([sys.executable, "-c", _RENDER_ONLY, json.dumps(RESOLUTIONS), str(n_frames)],
                             env=env, capture_output=True, text=True, timeout=600, check=True)
        return json.loads(res.stdout.strip().splitlines()[-1])
    except (subprocess.SubprocessError, ValueError, IndexError) as exc:  # report, never fail the benchmark
        print(f"single-thread render measurement failed: {exc}", file=sys.stderr)
        return {}


def speed_table(speed, render_1t) -> tuple[list[str], list[list]]:
    headers = ["image", "cv2 threads", "render (ms)", "render, llvmpipe 1 thread (ms)", "extract, no prior (ms)",
               "extract, tracking (ms)", "estimate (us)", "render+track+estimate (ms)", "frames/s",
               "frames/s without render"]
    rows = []
    for s in speed:
        r1 = render_1t.get(s["image"])
        rows.append([s["image"], str(s["cv2_threads"]), f"{s['render_ms']:.1f}", f"{r1:.1f}" if r1 else "n/a",
                     f"{s['extract_detect_ms']:.2f}", f"{s['extract_track_ms']:.2f}", f"{s['estimate_us']:.1f}",
                     f"{s['total_ms']:.1f}", f"{s['fps']:.1f}", f"{s['fps_without_render']:.0f}"])
    return headers, rows


# ---- overlay ----------------------------------------------------------------------------


def save_overlay(sim, pose, path: Path) -> None:
    """Rendered 2048 x 1536 frame (shown at half size) with the extracted edges, and a 4x zoom on leg 1's end."""
    sim.set_pose(pose)
    img = sim.render_camera()
    ext = extract_leg_lines(img, sim.camera)
    bgr = np.ascontiguousarray(img[:, :, ::-1])
    shift = 4  # cv2 fixed-point sub-pixel drawing; pixel centres are at +0.5
    scale = 1 << shift

    def draw(canvas, zoom: float, origin, thickness: int) -> None:
        for i in range(3):
            for j in range(2):
                if not ext.found[i, j]:
                    continue
                p0, p1 = ext.segments_px[i, j]
                q = [tuple(int(round(((p - origin) * zoom - 0.5)[k] * scale)) for k in range(2)) for p in (p0, p1)]
                cv2.line(canvas, q[0], q[1], LEG_BGR[i], thickness, cv2.LINE_AA, shift)

    full = cv2.resize(bgr, (1024, 768), interpolation=cv2.INTER_AREA)
    draw(full, 0.5, np.zeros(2), 2)
    for i in range(3):
        c = np.nanmean(ext.segments_px[i].reshape(-1, 2), axis=0) * 0.5
        if np.all(np.isfinite(c)):
            cv2.putText(full, f"leg {i + 1}", (int(c[0]) + 8, int(c[1]) - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.8,
                        LEG_BGR[i], 2, cv2.LINE_AA)
    seg = ext.segments_px[0].reshape(-1, 2)
    size, zoom = 192, 4.0
    if np.all(np.isfinite(seg)):  # centre on the band's left end (leg 1's far end, rounded in the image)
        centre = np.array([seg[:, 0].min() - 0.25 * size, seg[:, 1].mean()])
    else:
        centre = np.array([1024.0, 768.0])
    o = np.clip(centre - size / 2, 0, np.array([2048, 1536]) - size).astype(int)
    crop = cv2.resize(bgr[o[1]:o[1] + size, o[0]:o[0] + size], (int(size * zoom),) * 2,
                      interpolation=cv2.INTER_NEAREST)
    draw(crop, zoom, o.astype(float), 1)
    cv2.putText(crop, f"leg 1 end, {zoom:g}x; leg-end points used: {ext.cap_points[0]}", (10, int(size * zoom) - 16),
                cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 200, 255), 2, cv2.LINE_AA)
    cv2.imwrite(str(path), np.hstack([full, crop]))


# ---- driver -----------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    n = 10 if args.quick else args.n_poses
    out = R.ensure_dir(args.out)
    poses = sample_workspace_poses(np.random.default_rng(args.seed), n)
    sim = MEPaMSim()
    try:
        studies = [accuracy_study(sim, poses, w, h) for w, h in RESOLUTIONS]
        n_speed = 3 if args.quick else 10
        speed = speed_study(sim, poses, n_speed)
        render_1t = render_single_thread_ms(n_speed)
        best = min(range(n), key=lambda k: studies[0]["rows"][k]["pos_err_m"]
                   if studies[0]["rows"][k]["cap_points_leg1"] > 0 else math.inf)
        save_overlay(sim, poses[best], out / "vision_overlay.png")
    finally:
        sim.close()

    a_h, a_r = accuracy_table(studies)
    l_h, l_r = line_table(studies)
    s_h, s_r = speed_table(speed, render_1t)
    text = "\n\n".join([
        f"# Vision: edge lines from rendered images ({n} workspace poses, seed {args.seed})",
        R.cpu_summary(),
        "## Pose accuracy (B_1 position, geodesic orientation angle)", R.markdown_table(a_h, a_r),
        "## Line accuracy (distance to the exact edge at both ends of the visible segment)",
        R.markdown_table(l_h, l_r),
        "## Speed per frame (median)", R.markdown_table(s_h, s_r),
    ])
    print(text)
    R.write_text(out / "vision.md", text)
    R.write_csv(out / "vision_accuracy.csv", a_h, a_r)
    R.write_csv(out / "vision_lines.csv", l_h, l_r)
    R.write_csv(out / "vision_speed.csv", s_h, s_r)
    keys = list(studies[0]["rows"][0])
    R.write_csv(out / "vision_poses.csv", ["image"] + keys,
                [[f"{st['width']}x{st['height']}"] + [r[k] for k in keys] for st in studies for r in st["rows"]])
    print(f"\nwrote {out}/vision.md, vision_*.csv, vision_overlay.png")
    return 0
