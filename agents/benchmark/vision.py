"""``vision`` mode: edge lines extracted from MuJoCo-rendered leg-camera images, vs the paper's noise.

Random workspace poses (``sample_workspace_poses(default_rng(--seed), n)``): ``--n-poses`` at
640 x 480 (``camera.scaled``) and the first ``--n-poses-large`` of them at 2048 x 1536 (the
paper's camera):

1. Accuracy: ``MEPaMSim.set_pose`` -> ``render_camera`` -> ``extract_leg_lines`` (no prior)
   -> ``estimate_pose_from_lines``; also the paper's 1-pixel model
   (``leg_edge_lines(pose, noise="paper")``) on the same poses, and with ``--v0`` v0's camera
   and leg-camera rendering (roll 0, 4 multisamples, every part drawn, leg-end fit).
   Position error ``|B_1 - B_1_true|`` (m): median, p90, max and the share of frames beyond
   1e-4 m (failed frames count as beyond); orientation error = geodesic angle (rad).
2. Line accuracy: distance (px) of each extracted line to the exact line
   (``leg_edge_lines(pose, camera)``) at the two ends of its visible segment (the extent of
   the fitted edge points), per leg.
3. Speed, per frame: render, extraction (no prior / with the true pose as prior, as when
   tracking), estimation; total = render + tracking extraction + estimation, for today's
   settings and for v0's (roll 0, 4 multisamples, every part drawn), frame by frame in the
   same run, with their ratio; and the env's steps/s with image observations (96 x 72) and
   with the ``vision_image`` pose source (640 x 480 at 250 Hz), also against v0's settings
   (``camera=PinholeCamera(roll_rad=0.0)`` and the simulator's ``options`` set to v0's
   leg-camera rendering). MuJoCo renders through whatever OpenGL ``MUJOCO_GL`` gives
   (EGL: a GPU if there is one, else Mesa's llvmpipe); nothing here assumes either, and
   ``--timing-only`` measures just this part on a new machine. A subprocess also times
   rendering with ``LP_NUM_THREADS=1`` (llvmpipe on one core; no effect on a GPU).

Outputs (``--out``): ``vision.md`` (the tables, also printed), ``vision_accuracy.csv``,
``vision_lines.csv``, ``vision_speed.csv``, ``vision_env_speed.csv``, ``vision_poses.csv``
(per pose), and ``vision_overlay.png`` (extracted edges over a rendered frame, with a zoom on
a leg end).
"""

from __future__ import annotations

import argparse
import dataclasses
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
from mepam_env.sim import MEPaMSim, SimOptions  # noqa: E402
from mepam_env.vision import (PinholeCamera, estimate_pose_from_lines, extract_leg_lines,  # noqa: E402
                              leg_edge_lines, line_distance_px)

from ..paths import results_dir, results_help
from . import report as R  # noqa: E402

RESOLUTIONS = ((2048, 1536), (640, 480))
LEG_BGR = ((60, 60, 255), (60, 220, 60), (255, 140, 40))  # leg 1 red, 2 green, 3 blue (BGR)


V0_CAMERA = PinholeCamera(roll_rad=0.0)
"""MEPaM-Haptic-v0's leg camera (no roll: leg 1's edges horizontal)."""
V0_RENDER = {"leg_camera_offsamples": 4, "leg_camera_scene": "all"}
"""v0's leg-camera rendering (``SimOptions`` fields): 4 multisamples, every part drawn."""
DEFAULT_SEED = 20261216


def v0_sim() -> MEPaMSim:
    """A simulator with v0's leg camera and leg-camera rendering."""
    return MEPaMSim(camera=V0_CAMERA, options=SimOptions(**V0_RENDER))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=str(results_dir("vision")), help=results_help("vision"))
    parser.add_argument("--quick", action="store_true",
                        help="20 poses at 640 x 480, 5 at 2048 x 1536, fewer timing frames and env steps (~1-2 min)")
    parser.add_argument("--n-poses", type=int, default=200, help="random workspace poses at 640 x 480")
    parser.add_argument("--n-poses-large", type=int, default=50, help="of them, rendered at 2048 x 1536 too")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of the pose sampler")
    parser.add_argument("--v0", action="store_true", help="also the accuracy with v0's camera and rendering")
    parser.add_argument("--timing-only", action="store_true",
                        help="only the speed tables (render, extraction, estimation, env steps/s vs v0's settings)")


def _errors(est, pose) -> tuple[float, float]:
    """(position error m, geodesic angle rad) of an estimate (``Pose.error_to``); NaNs when it failed."""
    if not est.ok:
        return math.nan, math.nan
    return est.pose.error_to(pose)


# ---- 1 + 2: accuracy ------------------------------------------------------------------


def accuracy_study(sim, poses, width: int, height: int, sim_v0=None) -> dict:
    """Per-pose errors of the extraction (and of v0's settings with ``sim_v0``) and paper noise."""
    cam = sim.camera.scaled(width, height)
    rows = []
    line_err = np.full((len(poses), 3, 2, 2), np.nan)  # pose, leg, edge, end
    for k, pose in enumerate(R.progress(poses, desc=f"accuracy {width}x{height}")):
        sim.set_pose(pose)
        img = sim.render_camera(width, height)
        ext = extract_leg_lines(img, cam)
        exact = leg_edge_lines(pose, cam)
        paper = leg_edge_lines(pose, cam, noise="paper")
        e_img = _errors(estimate_pose_from_lines(ext.lines, cam), pose) if ext.ok else (math.nan, math.nan)
        e_pap = _errors(estimate_pose_from_lines(paper, cam), pose)
        e_v0 = (math.nan, math.nan)
        if sim_v0 is not None:
            cam0 = sim_v0.camera.scaled(width, height)
            sim_v0.set_pose(pose)
            ext0 = extract_leg_lines(sim_v0.render_camera(width, height), cam0)
            e_v0 = _errors(estimate_pose_from_lines(ext0.lines, cam0), pose) if ext0.ok else (math.nan, math.nan)
        for i in range(3):
            for j in range(2):
                if ext.found[i, j]:
                    line_err[k, i, j] = line_distance_px(ext.lines[i, j], exact[i, j], ext.segments_px[i, j])
        rows.append({"pose": k, "ok": ext.ok, "reason": ext.reason, "cap_points_leg1": int(ext.cap_points[0]),
                     "pos_err_m": e_img[0], "ori_err_rad": e_img[1], "pos_err_v0_m": e_v0[0],
                     "ori_err_v0_rad": e_v0[1], "pos_err_paper_m": e_pap[0], "ori_err_paper_rad": e_pap[1],
                     "max_line_err_px": float(np.nanmax(line_err[k])) if ext.found.any() else math.nan})
    return {"rows": rows, "line_err": line_err, "width": width, "height": height, "v0": sim_v0 is not None}


BEYOND_M = 1e-4
"""Position error of the "beyond" column (m)."""


def _stats(x) -> dict:
    """median, p90, max of the finite values; n finite, n total, share beyond BEYOND_M (failures count)."""
    x = np.asarray(list(x), dtype=float)
    f = x[np.isfinite(x)]
    out = {"n": len(f), "total": len(x), "beyond": float(np.mean(~(x <= BEYOND_M))) if len(x) else math.nan}
    if not len(f):
        return dict(out, median=math.nan, p90=math.nan, max=math.nan)
    return dict(out, median=float(np.median(f)), p90=float(np.percentile(f, 90)), max=float(f.max()))


def accuracy_table(studies) -> tuple[list[str], list[list]]:
    headers = ["image", "lines from", "n ok", "median pos err (m)", "p90 pos err (m)", "max pos err (m)",
               f"frames > {BEYOND_M:g} m", "median ori err (rad)", "p90 ori err (rad)", "paper / this (median pos)"]
    rows = []
    for st in studies:
        res = f"{st['width']}x{st['height']}"
        paper_med = _stats(r["pos_err_paper_m"] for r in st["rows"])["median"]
        variants = [("extracted", "pos_err_m", "ori_err_rad")]
        if st["v0"]:
            variants.append(("extracted, v0 camera + rendering", "pos_err_v0_m", "ori_err_v0_rad"))
        variants.append(("paper 1-px noise", "pos_err_paper_m", "ori_err_paper_rad"))
        for label, kp, ko in variants:
            p = _stats(r[kp] for r in st["rows"])
            o = _stats(r[ko] for r in st["rows"])
            rows.append([res, label, f"{p['n']}/{p['total']}", R.fmt_sci(p["median"]), R.fmt_sci(p["p90"]),
                         R.fmt_sci(p["max"]), f"{100 * p['beyond']:.1f} %", R.fmt_sci(o["median"]),
                         R.fmt_sci(o["p90"]), f"{paper_med / p['median']:.1f}" if p["median"] > 0 else "n/a"])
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


def _frame_times(sim, poses, width: int, height: int) -> dict:
    """Median per-frame render, extraction (no prior / tracking) and estimation times of one simulator."""
    cam = sim.camera.scaled(width, height)
    frames = []
    for pose in poses:
        sim.set_pose(pose)
        sim.render_camera(width, height)  # warm-up (renderer creation, first frame)
        frames.append((pose, sim.render_camera(width, height)))
    render_ms = []
    for pose, _ in frames:
        sim.set_pose(pose)
        render_ms.append(_median_ms(lambda: sim.render_camera(width, height), 3))
    extract_leg_lines(frames[0][1], cam)  # warm-up (JIT caches)
    det = float(np.median([_median_ms(lambda im=im: extract_leg_lines(im, cam), 3) for _, im in frames]))
    trk = float(np.median([_median_ms(lambda im=im, p=p: extract_leg_lines(im, cam, prior=p), 3)
                           for p, im in frames]))
    lines = extract_leg_lines(frames[0][1], cam).lines
    est_us = R.median_call_time_us(estimate_pose_from_lines, lines, cam, n_batches=10)
    rnd = float(np.median(render_ms))
    total = rnd + trk + est_us * 1e-3
    return {"render_ms": rnd, "extract_detect_ms": det, "extract_track_ms": trk, "estimate_us": est_us,
            "total_ms": total, "fps": 1e3 / total, "fps_without_render": 1e3 / (trk + est_us * 1e-3)}


def speed_study(sim, sim_v0, poses, n_frames: int, rounds: int = 2) -> list[dict]:
    """Per resolution, today's settings and v0's, timed in alternating rounds (best median of the rounds)."""
    out = []
    for width, height in RESOLUTIONS:
        best = {}
        for _ in range(rounds):
            for label, s in (("today", sim), ("v0", sim_v0)):
                t = _frame_times(s, poses[:n_frames], width, height)
                prev = best.get(label)
                best[label] = t if prev is None else {k: min(prev[k], t[k]) if "fps" not in k else max(prev[k], t[k])
                                                      for k in t}
        for label in ("today", "v0"):
            out.append(dict(best[label], image=f"{width}x{height}", settings=label))
    return out


def _env_steps_per_s(kwargs: dict, v0: bool, steps: int, seed: int = 0) -> "callable":
    """A closure timing ``steps`` random-action steps of the env (v0's camera and rendering if ``v0``)."""
    import gymnasium as gym

    import mepam_env  # noqa: F401  (registers the env)

    kw = dict(kwargs, camera=V0_CAMERA) if v0 else dict(kwargs)
    env = gym.make("MEPaM-Haptic-v0", disable_env_checker=True, **kw)
    if v0:
        sim = env.unwrapped.sim
        sim.options = dataclasses.replace(sim.options, **V0_RENDER)  # read by every render
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def loop(n):
        for _ in range(n):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()

    loop(max(10, steps // 10))  # warm-up

    def timed():
        t0 = time.perf_counter()
        loop(steps)
        return steps / (time.perf_counter() - t0)

    timed.close = env.close
    return timed


def env_speed_study(quick: bool) -> list[dict]:
    """Steps/s (best of alternating repeats) with image observations and with vision_image, today vs v0."""
    cfgs = [("image obs 96x72", {"obs_mode": "image"}, 500 if quick else 2000),
            ("plucker / vision_image 640x480", {"pose_source": "vision_image"}, 100 if quick else 300)]
    out = []
    for label, kwargs, steps in cfgs:
        runs = {"today": _env_steps_per_s(kwargs, False, steps), "v0": _env_steps_per_s(kwargs, True, steps)}
        best = {k: 0.0 for k in runs}
        for _ in range(2):
            for k, fn in runs.items():
                best[k] = max(best[k], fn())
        for fn in runs.values():
            fn.close()
        out.append({"config": label, "today_steps_per_s": best["today"], "v0_steps_per_s": best["v0"],
                    "ratio": best["today"] / best["v0"]})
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
    headers = ["image", "settings", "render (ms)", "render, llvmpipe 1 thread (ms)", "extract, no prior (ms)",
               "extract, tracking (ms)", "estimate (us)", "render+track+estimate (ms)", "frames/s",
               "frames/s without render"]
    rows = []
    for s in speed:
        r1 = render_1t.get(s["image"]) if s["settings"] == "today" else None
        rows.append([s["image"], s["settings"], f"{s['render_ms']:.1f}", f"{r1:.1f}" if r1 else "n/a",
                     f"{s['extract_detect_ms']:.2f}", f"{s['extract_track_ms']:.2f}", f"{s['estimate_us']:.1f}",
                     f"{s['total_ms']:.1f}", f"{s['fps']:.1f}", f"{s['fps_without_render']:.0f}"])
    return headers, rows


def speed_ratio_table(speed) -> tuple[list[str], list[list]]:
    """Today / v0 per image size: time ratios (v0 time / today's: > 1 is faster) and the frame-rate ratio."""
    headers = ["image", "render speed-up", "extract (no prior) speed-up", "extract (tracking) speed-up",
               "estimate speed-up", "frames/s today", "frames/s v0", "frames/s ratio"]
    rows = []
    by = {(s["image"], s["settings"]): s for s in speed}
    for width, height in RESOLUTIONS:
        t, v = by[(f"{width}x{height}", "today")], by[(f"{width}x{height}", "v0")]
        rows.append([f"{width}x{height}"] + [f"{v[k] / t[k]:.2f}x" for k in
                                             ("render_ms", "extract_detect_ms", "extract_track_ms", "estimate_us")]
                    + [f"{t['fps']:.1f}", f"{v['fps']:.1f}", f"{t['fps'] / v['fps']:.2f}x"])
    return headers, rows


def env_speed_table(env_speed) -> tuple[list[str], list[list]]:
    headers = ["env (1 kHz control)", "steps/s today", "real-time factor today", "steps/s v0 settings",
               "real-time factor v0", "ratio"]
    return headers, [[e["config"], f"{e['today_steps_per_s']:,.0f}", f"{e['today_steps_per_s'] / 1e3:.2f}",
                      f"{e['v0_steps_per_s']:,.0f}", f"{e['v0_steps_per_s'] / 1e3:.2f}", f"{e['ratio']:.2f}x"]
                     for e in env_speed]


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
    n = 20 if args.quick else args.n_poses
    n_large = min(n, 5 if args.quick else args.n_poses_large)
    out = R.ensure_dir(args.out)
    poses = sample_workspace_poses(np.random.default_rng(args.seed), n)
    sim, sim_v0 = MEPaMSim(), v0_sim()
    studies = []
    try:
        if not args.timing_only:
            v0 = sim_v0 if args.v0 else None
            studies = [accuracy_study(sim, poses[:n_large], 2048, 1536, v0), accuracy_study(sim, poses, 640, 480, v0)]
        n_speed = 3 if args.quick else 10
        speed = speed_study(sim, sim_v0, poses, n_speed, rounds=1 if args.quick else 2)
        render_1t = render_single_thread_ms(n_speed)
        if studies:
            rows = studies[0]["rows"]
            best = min(range(len(rows)), key=lambda k: rows[k]["pos_err_m"] if rows[k]["ok"] else math.inf)
            save_overlay(sim, poses[best], out / "vision_overlay.png")
    finally:
        sim.close()
        sim_v0.close()
    env_speed = env_speed_study(args.quick)

    s_h, s_r = speed_table(speed, render_1t)
    q_h, q_r = speed_ratio_table(speed)
    e_h, e_r = env_speed_table(env_speed)
    what = "timing only" if args.timing_only else f"{n} workspace poses at 640x480, {n_large} at 2048x1536"
    parts = [f"# Vision: edge lines from rendered images ({what}, seed {args.seed})", R.cpu_summary()]
    if studies:
        a_h, a_r = accuracy_table(studies)
        l_h, l_r = line_table(studies)
        parts += ["## Pose accuracy (B_1 position, geodesic orientation angle)", R.markdown_table(a_h, a_r),
                  "## Line accuracy (distance to the exact edge at both ends of the visible segment)",
                  R.markdown_table(l_h, l_r)]
    parts += ["## Speed per frame (median; today's settings and v0's, same run)", R.markdown_table(s_h, s_r),
              "## Speed-up over v0's settings (v0 time / today's time)", R.markdown_table(q_h, q_r),
              "## Env steps/s (random actions; today's settings vs v0's, alternating repeats)",
              R.markdown_table(e_h, e_r)]
    text = "\n\n".join(parts)
    print(text)
    R.write_text(out / "vision.md", text)
    R.write_csv(out / "vision_speed.csv", s_h, s_r)
    R.write_csv(out / "vision_env_speed.csv", e_h, e_r)
    if studies:
        R.write_csv(out / "vision_accuracy.csv", a_h, a_r)
        R.write_csv(out / "vision_lines.csv", l_h, l_r)
        keys = list(studies[0]["rows"][0])
        R.write_csv(out / "vision_poses.csv", ["image"] + keys,
                    [[f"{st['width']}x{st['height']}"] + [r[k] for k in keys] for st in studies for r in st["rows"]])
    print(f"\nwrote {out}/vision.md and its csv files" + (", vision_overlay.png" if studies else ""))
    return 0
