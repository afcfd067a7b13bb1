"""``controllers`` mode: pose source x controller x held-out profile x virtual environment x seed.

Every episode runs ``MEPaM-Haptic-v0`` (plucker observations, residual actions unless a trained
run says otherwise) with :func:`agents.metrics.run_episode` and a :class:`~.traces.PoseRecorder`.

Grid
----
* pose sources (:data:`SOURCES`): oracle, encoder, vision with the noise models none, paper,
  ('gaussian', 0.3 px), ('gaussian', 1.0 px), and vision_image (rendered frames + extraction;
  ~30 steps/s, so it runs on a reduced sub-grid: seed 0 and the wall task only);
* controllers: ``zero`` (:class:`ZeroResidual`, the paper's controller), ``handwritten``
  (:class:`DampedInertiaResidual`), and each ``--run RUN_DIR`` (SB3 model + VecNormalize via
  :func:`agents.runs.load_run`; the run's own env kwargs are kept except the grid's keys);
* profiles: :data:`mepam_env.env.HELD_OUT_PROFILES`; tasks (:func:`make_task`): ``wall`` (a
  floor 3 mm below the home centroid, K = 2,000 N/m, b = K T), ``sphere`` (a 3 cm ball whose
  top is 3 mm below it), ``spring`` (the default spring to the home pose);
* seeds: reset noise 2 mm / 0.02 rad, the noise realisation; every controller sees the same
  episodes (same seeds).

Metrics per episode (aggregated per cell over seeds)
---------------------------------------------------
* ``force_rmse_n`` / ``moment_rmse_nm``: RMS of |felt - ideal| (vector norm, :mod:`agents.metrics`,
  pooled over the cell's steps); ``force_max_n`` / ``moment_max_nm``: max over steps;
* ``settling_s`` / ``overshoot_pct`` (wall and sphere tasks, profiles that push steadily:
  :data:`STEADY_PROFILES`): :func:`~.traces.step_response` of the true penetration, 5 % band
  from contact onset, final value = mean of the last 0.5 s; NaN without contact or when not
  settled (the ``settled`` column counts the episodes that did); overshoot = (peak - final) / final;
* ``est_mm`` / ``est_deg``: mean position (B_1) and rotation error of X_hat;
* ``saturation_pct``: mean fraction of motors at the torque limit;
* ``energy_mj``: passivity violation ``max(0, max_t G(t))`` of :mod:`.traces` (energy the
  rendered environment + residual created: work of the commanded wrench on the true motion plus
  the environment's potential at the true pose; the command is the env's
  ``info["wrench_commanded"]``, after the residual gate); ``energy_end_mj``: ``G(end)``;
* ``port_created_mj``: energy created at the user port, ``max(0, -min_t E(t))`` of the env's
  ``info["energy_user_port_j"]`` (DESIGN.md 8: the grip wrench on the true handle motion);
  ``port_end_mj``: ``E(end)`` (energy the device absorbed from the hand);
* ``steps_per_s``: episode steps / wall time (env + agent);
* ``terminated``: fraction of episodes ended early.

Outputs (``--out``, default ``results/controllers``): ``cells.{md,csv}``, ``summary.{md,csv}``,
``episodes.csv`` and PNG plots (:mod:`.controllers_plots`).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # read once, when mujoco is imported (by mepam_env.env, below)

import numpy as np  # noqa: E402

from agents.baselines import DampedInertiaResidual, ZeroResidual  # noqa: E402
from agents.metrics import NormalizedAgent, run_episode  # noqa: E402
from agents.paths import results_dir, results_help  # noqa: E402
from agents.runs import load_run  # noqa: E402  (imports torch / SB3 only when a run is loaded)
from mepam_env.env import HELD_OUT_PROFILES, MEPaMHapticEnv  # noqa: E402
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall, Sphere, Spring  # noqa: E402

from . import report as R  # noqa: E402
from .controllers_plots import make_plots  # noqa: E402
from .optional import has_image_extraction  # noqa: E402
from .traces import PoseRecorder, energy_balance, energy_created_j, step_response, user_port_created_j  # noqa: E402
from .source_table import pick  # noqa: E402

SOURCES: dict[str, dict] = pick("oracle", "encoder", "vision none", "vision paper", "vision gauss 0.3",
                                "vision gauss 1.0", "vision_image")
"""Grid label -> pose-source kwargs of the env."""
SLOW_SOURCES = ("vision_image",)
"""Run on seed 0 and the first task only (rendering + extraction is ~30 steps/s)."""
TASKS = ("wall", "sphere", "spring")
CONTACT_TASKS = ("wall", "sphere")
STEADY_PROFILES = ("ramp", "constant", "step", "push_into_wall")
"""Profiles whose push settles to a constant (settling and overshoot are reported for these only)."""
BASE_CONTROLLERS = ("zero", "handwritten")
GRID_KEYS = ("pose_source", "noise", "task", "profile", "episode_length_s", "reset_noise_m", "reset_noise_rad",
             "render_mode")
"""Env kwargs the grid sets (a trained run's own values of these are overridden)."""
RESET_NOISE = {"reset_noise_m": 0.002, "reset_noise_rad": 0.02}
SETTLE_BAND = 0.05
QUICK = dict(sources=("oracle", "encoder", "vision none", "vision paper", "vision gauss 0.3", "vision gauss 1.0"),
             profiles=("ramp", "chirp"), tasks=("wall", "spring"), seeds=1, episode_s=1.5)


def make_task(name: str):
    """The benchmark's virtual environments (module docstring), built around the home centroid."""
    c = np.asarray(HOME_CENTROID_M, float)
    if name == "wall":
        return PlaneWall(point_m=(c[0], c[1], c[2] - 0.003))
    if name == "sphere":
        return Sphere(center_m=(c[0], c[1], c[2] - 0.003 - 0.03), radius_m=0.03)
    if name == "spring":
        return Spring()
    raise ValueError(f"unknown benchmark task {name!r}; valid: {TASKS}")


# ---- controllers ---------------------------------------------------------------------

_RUN_CACHE: dict[str, tuple] = {}


def _load_run(path: str):
    if path not in _RUN_CACHE:
        _RUN_CACHE[path] = load_run(path)
    return _RUN_CACHE[path]


def run_label(path: str) -> str:
    return "run:" + Path(path).resolve().name


def controller_env_kwargs(controller: str, runs: dict[str, str]) -> dict:
    """Env kwargs a controller needs (a trained run's config minus the grid keys)."""
    if controller in BASE_CONTROLLERS:
        return {"obs_mode": "plucker", "action_mode": "residual"}
    cfg = _load_run(runs[controller])[2]
    return {k: v for k, v in cfg.env_kwargs.items() if k not in GRID_KEYS}


def make_agent(controller: str, env, runs: dict[str, str]):
    u = env.unwrapped
    if controller == "zero":
        return ZeroResidual(env.action_space)
    if controller == "handwritten":
        if u.action_mode != "residual":
            raise ValueError("the hand-written residual needs action_mode='residual'")
        s = u.action_scale
        return DampedInertiaResidual(env.action_space, residual_force_n=float(s[0]), residual_moment_nm=float(s[3]),
                                     control_dt_s=u.dt)
    model, vn, _ = _load_run(runs[controller])
    return NormalizedAgent(model, vn)


# ---- one episode ---------------------------------------------------------------------

def run_job(job: dict) -> dict:
    """One episode of the grid -> metrics (and arrays for the plots when ``job['keep']``)."""
    out = {k: job[k] for k in ("source", "controller", "task", "profile", "seed")}
    try:
        kw = {**controller_env_kwargs(job["controller"], job["runs"]), **SOURCES[job["source"]], **RESET_NOISE,
              "device_errors": job.get("device_errors", "none")}
        env = MEPaMHapticEnv(task=make_task(job["task"]), profile=job["profile"], episode_length_s=job["episode_s"],
                             **kw)
        agent = make_agent(job["controller"], env, job["runs"])
        rec = PoseRecorder()
        res = run_episode(env, agent, seed=job["seed"], frame_fn=rec)
        env.close()
    except Exception as exc:  # noqa: BLE001 - one broken cell must not kill the grid
        out["error"] = f"{type(exc).__name__}: {exc}"
        return out
    g = energy_balance(rec.centroids, rec.rotations, rec.commanded_wrench(), rec.venv)
    e_port = rec.energy_user_port_j
    fe, me = np.linalg.norm(res.force_error, axis=1), np.linalg.norm(res.moment_error, axis=1)
    sr = {"settling_time_s": math.nan, "overshoot_pct": math.nan, "onset_s": math.nan}
    if job["task"] in CONTACT_TASKS and job["profile"] in STEADY_PROFILES:
        sr = step_response(res.times_s, rec.penetration_m(), 0.5, SETTLE_BAND)
    out.update(
        steps=res.length, f_sq=float(np.sum(fe ** 2)), m_sq=float(np.sum(me ** 2)),
        force_rmse_n=float(np.sqrt(np.mean(fe ** 2))), force_max_n=float(fe.max()),
        moment_rmse_nm=float(np.sqrt(np.mean(me ** 2))), moment_max_nm=float(me.max()),
        settling_s=sr["settling_time_s"], overshoot_pct=sr["overshoot_pct"], contact=math.isfinite(sr["onset_s"]),
        est_mm=float(res.estimation_error_m.mean() * 1e3), est_deg=float(np.degrees(res.estimation_error_rad.mean())),
        saturation_pct=float(res.saturation.mean() * 100.0), energy_mj=energy_created_j(g) * 1e3,
        energy_end_mj=float(g[-1]) * 1e3, port_created_mj=user_port_created_j(e_port) * 1e3,
        port_end_mj=float(e_port[-1]) * 1e3, steps_per_s=res.length / res.wall_time_s,
        terminated=bool(res.terminated), termination=res.termination, ret=res.episode_return,
        est_sample_mm=res.estimation_error_m[:: max(1, res.length // 200)] * 1e3,
        est_sample_deg=np.degrees(res.estimation_error_rad[:: max(1, res.length // 200)]),
    )
    if job.get("keep"):
        out["trace"] = {"t": res.times_s, "felt": res.wrench_felt, "ideal": res.wrench_ideal}
    return out


# ---- grid and aggregation ------------------------------------------------------------

def build_jobs(sources, controllers, tasks, profiles, seeds: int, episode_s: float, runs: dict[str, str],
               device_errors: str = "none") -> list:
    plot_task = "wall" if "wall" in tasks else tasks[0]
    plot_profile = "ramp" if "ramp" in profiles else profiles[0]
    jobs = []
    for src in sources:
        slow = src in SLOW_SOURCES
        for ctrl in controllers:
            for task in (tasks[:1] if slow else tasks):
                for prof in profiles:
                    for s in range(1 if slow else seeds):
                        jobs.append(dict(source=src, controller=ctrl, task=task, profile=prof, seed=s,
                                         episode_s=episode_s, runs=runs, device_errors=device_errors,
                                         keep=(task == plot_task and prof == plot_profile and s == 0)))
    return jobs


def run_jobs(jobs: list, workers: int) -> list:
    if workers <= 1:
        return [run_job(j) for j in R.progress(jobs, "controllers")]
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        return list(R.progress(ex.map(run_job, jobs), "controllers", total=len(jobs)))


def _nanmean(x) -> float:
    x = np.asarray([v for v in x if v is not None], float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else math.nan


def aggregate(episodes: list[dict], keys: tuple[str, ...]) -> list[dict]:
    """Group the episodes by ``keys``; RMSEs pooled over steps, maxima over episodes, the rest averaged."""
    groups: dict[tuple, list] = defaultdict(list)
    for e in episodes:
        if "error" not in e:
            groups[tuple(e[k] for k in keys)].append(e)
    rows = []
    for key, eps in groups.items():
        n = sum(e["steps"] for e in eps)
        contact = [e for e in eps if e["task"] in CONTACT_TASKS and e["profile"] in STEADY_PROFILES]
        rows.append({
            **dict(zip(keys, key)), "episodes": len(eps), "steps": n,
            "force_rmse_n": math.sqrt(sum(e["f_sq"] for e in eps) / n),
            "force_max_n": max(e["force_max_n"] for e in eps),
            "moment_rmse_nm": math.sqrt(sum(e["m_sq"] for e in eps) / n),
            "moment_max_nm": max(e["moment_max_nm"] for e in eps),
            "settling_s": _nanmean(e["settling_s"] for e in contact),
            "settled": f"{sum(math.isfinite(e['settling_s']) for e in contact)}/{len(contact)}" if contact else "",
            "overshoot_pct": _nanmean(e["overshoot_pct"] for e in contact),
            "est_mm": _nanmean(e["est_mm"] for e in eps), "est_deg": _nanmean(e["est_deg"] for e in eps),
            "saturation_pct": _nanmean(e["saturation_pct"] for e in eps),
            "energy_mj": _nanmean(e["energy_mj"] for e in eps), "energy_max_mj": max(e["energy_mj"] for e in eps),
            "energy_end_mj": _nanmean(e["energy_end_mj"] for e in eps),
            "port_created_mj": _nanmean(e["port_created_mj"] for e in eps),
            "port_created_max_mj": max(e["port_created_mj"] for e in eps),
            "port_end_mj": _nanmean(e["port_end_mj"] for e in eps),
            "steps_per_s": _nanmean(e["steps_per_s"] for e in eps),
            "terminated": sum(e["terminated"] for e in eps) / len(eps),
        })
    return rows


def _f(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


METRIC_COLS = (  # (key, header, format)
    ("force_rmse_n", "F RMSE (N)", ".3f"), ("force_max_n", "F max (N)", ".2f"),
    ("moment_rmse_nm", "M RMSE (N m)", ".4f"), ("moment_max_nm", "M max (N m)", ".3f"),
    ("settling_s", "settle 5% (s)", ".3f"), ("settled", "settled", "s"), ("overshoot_pct", "overshoot (%)", ".1f"),
    ("est_mm", "est. pos (mm)", ".3f"), ("est_deg", "est. rot (deg)", ".3f"), ("saturation_pct", "sat. (%)", ".2f"),
    ("energy_mj", "max G (mJ)", ".3f"), ("energy_end_mj", "G end (mJ)", "+.3f"),
    ("port_created_mj", "port created (mJ)", ".3f"), ("port_end_mj", "port E end (mJ)", "+.3f"),
    ("steps_per_s", "steps/s", ",.0f"),
    ("terminated", "term.", ".2f"),
)


def table(rows: list[dict], keys: tuple[str, ...]) -> tuple[str, list, list]:
    """(markdown, csv headers, csv rows) of aggregated rows."""
    headers = list(keys) + ["episodes"] + [h for _, h, _ in METRIC_COLS]
    md_rows = [[r[k] for k in keys] + [r["episodes"]] + [_f(r[k], f) for k, _, f in METRIC_COLS] for r in rows]
    csv_keys = list(keys) + ["episodes", "steps"] + [k for k, _, _ in METRIC_COLS] + ["energy_max_mj",
                                                                                       "port_created_max_mj"]
    return (R.markdown_table(headers, md_rows, align="l" * len(keys) + "r" * (len(headers) - len(keys))),
            csv_keys, [[r[k] for k in csv_keys] for r in rows])


# ---- command line ----------------------------------------------------------------------

def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("controllers"), help=results_help("controllers"))
    parser.add_argument("--quick", action="store_true",
                        help=f"sub-grid: {', '.join(QUICK['sources'])} x {', '.join(QUICK['profiles'])} x "
                             f"{', '.join(QUICK['tasks'])}, 1 seed, {QUICK['episode_s']} s episodes")
    parser.add_argument("--run", dest="runs", action="append", default=[], metavar="RUN_DIR",
                        help="trained run directory (agents.train); repeatable")
    parser.add_argument("--run-model", default="final", help="which model of each run: final, best or a .zip path")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell (default 3; --quick 1)")
    parser.add_argument("--sources", nargs="+", default=None, choices=list(SOURCES), metavar="SOURCE",
                        help=f"pose sources (default: all; choices: {', '.join(SOURCES)})")
    parser.add_argument("--tasks", nargs="+", default=None, choices=TASKS)
    parser.add_argument("--profiles", nargs="+", default=None, help="user profiles (default: HELD_OUT_PROFILES)")
    parser.add_argument("--controllers", nargs="+", default=list(BASE_CONTROLLERS), choices=BASE_CONTROLLERS)
    parser.add_argument("--episode-s", type=float, default=None, help="episode length (default 2 s; --quick 1.5 s)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (steps/s is then per worker)")
    parser.add_argument("--device-errors", default="none", choices=("none", "typical", "worn"),
                        help="simulated device errors (env device_errors; a device per seed, the same for every "
                             "source and controller)")


def run(args: argparse.Namespace) -> int:
    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    q = QUICK if args.quick else {}
    sources = list(args.sources or q.get("sources", SOURCES))
    notes = []
    if "vision_image" in sources and not has_image_extraction():
        sources.remove("vision_image")
        notes.append("vision_image skipped: mepam_env.vision.extraction is missing")
    elif args.quick and args.sources is None:
        notes.append("--quick: vision_image (~30 steps/s) left out; the full grid runs it on seed 0, task wall")
    tasks = tuple(args.tasks or q.get("tasks", TASKS))
    profiles = tuple(args.profiles or q.get("profiles", HELD_OUT_PROFILES))
    seeds = args.seeds or q.get("seeds", 3)
    episode_s = args.episode_s or q.get("episode_s", 2.0)
    runs = {}
    for path in args.runs:
        runs[run_label(path)] = path
        if args.run_model != "final":
            _RUN_CACHE[path] = load_run(path, which=args.run_model)
    controllers = list(args.controllers) + list(runs)
    print(R.cpu_summary())
    print(f"grid: {len(sources)} sources x {len(controllers)} controllers x {len(tasks)} tasks x {len(profiles)} "
          f"profiles x {seeds} seeds, {episode_s:g} s episodes; workers {args.workers}")
    device_errors = getattr(args, "device_errors", "none")
    jobs = build_jobs(sources, controllers, tasks, profiles, seeds, episode_s, runs, device_errors)
    with R.Stopwatch() as sw:
        episodes = run_jobs(jobs, args.workers)
    errors = [e for e in episodes if "error" in e]
    print(f"{len(episodes)} episodes ({sum(e.get('steps', 0) for e in episodes):,} steps) in {sw.elapsed_s:.1f} s; "
          f"{len(errors)} failed")
    for e in errors[:10]:
        print(f"  FAILED {e['source']} / {e['controller']} / {e['task']} / {e['profile']} / seed {e['seed']}: "
              f"{e['error']}")

    summary_rows = aggregate(episodes, ("source", "controller"))
    cell_rows = aggregate(episodes, ("source", "controller", "task", "profile"))
    md_s, hs, cs = table(summary_rows, ("source", "controller"))
    md_c, hc, cc = table(cell_rows, ("source", "controller", "task", "profile"))
    print("\n## Summary per pose source and controller (all tasks and profiles pooled)\n")
    print(md_s)
    print("\n## Cells (source x controller x task x profile, over seeds)\n")
    print(md_c)
    R.write_text(out / "summary.md", md_s)
    R.write_csv(out / "summary.csv", hs, cs)
    R.write_text(out / "cells.md", md_c)
    R.write_csv(out / "cells.csv", hc, cc)
    ep_keys = ("source", "controller", "task", "profile", "seed", "steps", "force_rmse_n", "force_max_n",
               "moment_rmse_nm", "moment_max_nm", "settling_s", "overshoot_pct", "est_mm", "est_deg",
               "saturation_pct", "energy_mj", "energy_end_mj", "port_created_mj", "port_end_mj", "steps_per_s",
               "terminated", "termination", "ret")
    R.write_csv(out / "episodes.csv", ep_keys + ("error",),
                [[e.get(k, "") for k in ep_keys + ("error",)] for e in episodes])
    with R.Stopwatch() as sw_plot:
        pngs = make_plots([e for e in episodes if "error" not in e], sources, out)
    R.write_text(out / "run.json", json.dumps({
        "quick": bool(args.quick), "sources": sources, "controllers": controllers, "tasks": tasks,
        "profiles": profiles, "seeds": seeds, "episode_s": episode_s, "runs": runs, "notes": notes,
        "device_errors": device_errors,
        "runtime_s": total.elapsed_s, "cpu": R.cpu_info()}, indent=2, default=str))
    print("\n## Notes")
    for n in notes:
        print(f"- {n}")
    print("- max G: passivity violation max(0, max_t G) of the commanded wrench's energy balance (agents/benchmark/"
          "traces.py); port created: energy created at the user port max(0, -min_t E), E = info"
          "['energy_user_port_j'] (grip wrench on the true handle motion); settle/overshoot: 5 % band on the true penetration (wall, sphere; steady pushes "
          f"{', '.join(STEADY_PROFILES)}), '-' = no contact, not settled or not applicable")
    print(f"- plots ({sw_plot.elapsed_s:.1f} s): " + ", ".join(str(p) for p in pngs))
    print(f"- wrote summary.{{md,csv}}, cells.{{md,csv}}, episodes.csv, run.json to {out}; "
          f"total run time {total.elapsed_s:.1f} s")
    return 1 if errors else 0
