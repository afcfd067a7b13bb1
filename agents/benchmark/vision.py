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
   leg-camera rendering), and against today's settings with the 512-facet links at every size
   and in the image observations (``SimOptions(leg_facet_tol_px=0, obs_leg_facets=512)``, the
   leg camera before the coarse link copies). Render times are given in wall time and in CPU
   time (``time.process_time``: llvmpipe's rasteriser threads included), the extraction in wall
   and thread time; ``LP_NUM_THREADS`` is printed. The env runs interleave the three settings
   over 5 rounds and report the median and the range of the per-round ratios. MuJoCo renders through whatever OpenGL ``MUJOCO_GL`` gives
   (EGL: a GPU if there is one, else Mesa's llvmpipe); nothing here assumes either, and
   ``--timing-only`` measures just this part on a new machine. A subprocess also times
   rendering with ``LP_NUM_THREADS=1`` (llvmpipe on one core; no effect on a GPU).

4. With ``--facets N ...``: the 640 x 480 trade-off between the link facets the leg camera draws
   and the accuracy (the same poses) and frames/s.

Outputs (``--out``): ``vision.md`` (the tables, also printed), ``vision_accuracy.csv``,
``vision_lines.csv``, ``vision_speed.csv``, ``vision_env_speed.csv``, ``vision_poses.csv``
(per pose), and ``vision_overlay.png`` (extracted edges over a rendered frame, with a zoom on
a leg end).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # read once, when mujoco is imported (by mepam_env.sim, below)

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from mepam_env.kinematics import sample_workspace_poses  # noqa: E402
from mepam_env.sim import MEPaMSim, SimOptions  # noqa: E402
from mepam_env.vision import (estimate_pose_from_lines, extract_leg_lines, leg_edge_lines,  # noqa: E402
                              line_distance_px)

from ..paths import results_dir, results_help
from . import report as R  # noqa: E402
from .vision_speed import (MAIN512_RENDER, RESOLUTIONS, V0_CAMERA, V0_RENDER,  # noqa: E402,F401
                           frame_times, env_speed_study, env_speed_table, lp_num_threads,
                           render_single_thread_ms, speed_ratio_table, speed_study, speed_table)

LEG_BGR = ((60, 60, 255), (60, 220, 60), (255, 140, 40))  # leg 1 red, 2 green, 3 blue (BGR)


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
    parser.add_argument("--facets", type=int, nargs="*", default=[],
                        help="also the 640 x 480 trade-off: accuracy and frames/s with the leg camera's links "
                             "drawn with each of these facet counts (e.g. 32 64 128 256 512)")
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


# ---- facets: accuracy vs frames/s at 640 x 480 ---------------------------------------------


def facet_tradeoff(facets, poses, n_speed: int, rounds: int = 2) -> tuple[list[str], list[list]]:
    """Per facet count N, the 640 x 480 leg camera drawing its links with N facets
    (``SimOptions(leg_facets_coarse=N, leg_facet_tol_px=1.0)``): accuracy on ``poses`` (failed, median,
    p90, max, share beyond 1e-4 m) and the pipeline's frames/s (wall and CPU, best of ``rounds``
    alternating rounds on the first ``n_speed`` poses)."""
    from mepam_env.sim.model import facet_sagitta_px

    sims = {n: MEPaMSim(options=SimOptions(leg_facets_coarse=n, leg_facet_tol_px=1.0)) for n in facets}
    try:
        acc = {n: accuracy_study(s, poses, 640, 480) for n, s in sims.items()}
        speed = {n: None for n in facets}
        for _ in range(rounds):
            for n, s in sims.items():
                t = frame_times(s, poses[:n_speed], 640, 480)
                prev = speed[n]
                speed[n] = t if prev is None else {k: min(prev[k], t[k]) if "fps" not in k else max(prev[k], t[k])
                                                   for k in t}
        cam = sims[facets[0]].camera.scaled(640, 480)
        params = sims[facets[0]].params
    finally:
        for s in sims.values():
            s.close()
    headers = ["link facets", "facet edge error at 0.1 m (px)", "failed", "median pos err (m)", "p90 pos err (m)",
               "max pos err (m)", f"frames > {BEYOND_M:g} m", "render wall (ms)", "render CPU (ms)",
               "frames/s wall", "frames/s CPU"]
    rows = []
    for n in facets:
        p = _stats(r["pos_err_m"] for r in acc[n]["rows"])
        t = speed[n]
        rows.append([str(n), f"{facet_sagitta_px(cam, params, n, 0.1):.4f}", f"{p['total'] - p['n']}/{p['total']}",
                     R.fmt_sci(p["median"]), R.fmt_sci(p["p90"]), R.fmt_sci(p["max"]), f"{100 * p['beyond']:.1f} %",
                     f"{t['render_ms']:.1f}", f"{t['render_cpu_ms']:.1f}", f"{t['fps']:.1f}", f"{t['fps_cpu']:.1f}"])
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
    n = 20 if args.quick else args.n_poses
    n_large = min(n, 5 if args.quick else args.n_poses_large)
    out = R.ensure_dir(args.out)
    poses = sample_workspace_poses(np.random.default_rng(args.seed), n)
    sim, sim_v0, sim_512 = MEPaMSim(), v0_sim(), MEPaMSim(options=SimOptions(**MAIN512_RENDER))
    studies = []
    try:
        if not args.timing_only:
            v0 = sim_v0 if args.v0 else None
            studies = [accuracy_study(sim, poses[:n_large], 2048, 1536, v0), accuracy_study(sim, poses, 640, 480, v0)]
        n_speed = 3 if args.quick else 10
        speed = speed_study({"today": sim, "512-facet links": sim_512, "v0": sim_v0}, poses, n_speed,
                            rounds=1 if args.quick else 2)
        render_1t = render_single_thread_ms(n_speed)
        if studies:
            rows = studies[0]["rows"]
            best = min(range(len(rows)), key=lambda k: rows[k]["pos_err_m"] if rows[k]["ok"] else math.inf)
            save_overlay(sim, poses[best], out / "vision_overlay.png")
    finally:
        for s in (sim, sim_v0, sim_512):
            s.close()
    facet_rows = facet_tradeoff(list(args.facets), poses, n_speed, 1 if args.quick else 2) if args.facets else None
    env_speed = env_speed_study(args.quick)

    s_h, s_r = speed_table(speed, render_1t)
    q_h, q_r = speed_ratio_table(speed)
    e_h, e_r = env_speed_table(env_speed)
    what = "timing only" if args.timing_only else f"{n} workspace poses at 640x480, {n_large} at 2048x1536"
    parts = [f"# Vision: edge lines from rendered images ({what}, seed {args.seed})",
             R.cpu_summary() + f"; LP_NUM_THREADS: {lp_num_threads()}; MUJOCO_GL: {os.environ.get('MUJOCO_GL')}"]
    if studies:
        a_h, a_r = accuracy_table(studies)
        l_h, l_r = line_table(studies)
        parts += ["## Pose accuracy (B_1 position, geodesic orientation angle)", R.markdown_table(a_h, a_r),
                  "## Line accuracy (distance to the exact edge at both ends of the visible segment)",
                  R.markdown_table(l_h, l_r)]
    parts += ["## Speed per frame (median; today's settings, the 512-facet links and v0's, same run; CPU = "
              "process time of the render, llvmpipe's threads included, and thread time of the extraction)",
              R.markdown_table(s_h, s_r),
              "## Speed-up over v0's settings and the 512-facet links (their time / today's time)",
              R.markdown_table(q_h, q_r),
              "## Env steps/s (random actions; interleaved rounds, median and range of the per-round ratios)",
              R.markdown_table(e_h, e_r)]
    if facet_rows is not None:
        parts += [f"## 640 x 480 trade-off: link facets vs accuracy ({n} poses) and frames/s",
                  R.markdown_table(*facet_rows)]
        R.write_csv(out / "vision_facets.csv", *facet_rows)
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
