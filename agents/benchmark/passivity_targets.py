"""Issue 10's passivity and transparency targets, per pose source x controller x device.

``python -m agents.benchmark.passivity_targets [--quick] [--seeds N] [--sources ...]``

Protocol (the issue's "what must hold"): vision at 250 Hz with 4 ms latency, the default hand,
the ``controllers`` benchmark's wall (a floor 3 mm below the home centroid, K = 2,000 N/m,
b = 2 N s/m), the ``ramp`` push (0 -> 3 N down over 1 s, then held), reset noise 2 mm /
0.02 rad, ``--episode-s`` (1.5 s) episodes, seeds ``0..N-1``; ``device_errors`` ``"none"`` and
``"typical"`` (a new device per seed). Sources that read the encoders (``encoder``,
``vision_fused``, ``vision*_complementary``) count only with ``"typical"``: with exact encoders they
are trivially perfect.

Per episode, from ``env.unwrapped.physics`` (public queries) after every step:

* user-port energy ``E_k = -sum_{j<=k} felt_j . twist_j dt`` (J): the energy the device absorbed
  from the hand (``felt`` is the wrench the device exerts on the hand, so the hand's wrench on
  the device is ``-felt``; ``twist`` the true centroid twist); energy created = ``max(0, -min E)``;
* force / moment RMSE: RMS of ``|felt - ideal|`` (``info``), pooled over the cell's steps.

Static pose-error RMS of a source: the same env with no virtual environment (``free``) and no
push (a zero constant force), the device at rest at its reset pose, ``--static-s`` (0.5 s) per
seed: RMS over steps after the first 50 ms of ``|c_hat - c|``, the estimated centroid's error
(the wall acts on the centroid). Transparency bound: ``oracle RMSE + 1.5 K (static RMS)`` with the
oracle RMSE of the same controller and device setting (the issue: latency and the loop's
dynamics may cost at most half of what the pose error alone costs).

Targets printed at the end: passivity (some controller creates <= 0.5 mJ with every vision
source: paper noise, Gaussian 0.3 px, images at 640 x 480) and transparency (met per row).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from agents.baselines import HAND_WRITTEN_CONTROLLERS, controller_env_kwargs, make_controller  # noqa: E402
from mepam_env.env import MEPaMHapticEnv  # noqa: E402
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall  # noqa: E402

from . import report as R  # noqa: E402
from .source_table import pick  # noqa: E402

WALL_K_N_PER_M = 2000.0
PASSIVITY_TARGET_MJ = 0.5
TRANSPARENCY_FACTOR = 1.5
SETTLE_SKIP_S = 0.05

SOURCES: dict[str, dict] = pick("oracle", "encoder", "vision none", "vision paper", "vision gauss 0.3", "vision_image",
                                "predicted none", "predicted paper", "predicted gauss 0.3", "predicted image",
                                "fused paper", "compl. paper", "compl. gauss 0.3", "compl. image")
"""Row label -> pose-source kwargs of the env."""
ENCODER_SOURCES = ("encoder", "fused paper", "compl. paper", "compl. gauss 0.3", "compl. image")
"""Rows that read the encoders: run with device_errors="typical" only."""
PASSIVITY_GROUPS = {"paper": ("vision paper", "predicted paper", "fused paper", "compl. paper"),
                    "gauss 0.3": ("vision gauss 0.3", "predicted gauss 0.3", "compl. gauss 0.3"),
                    "image": ("vision_image", "predicted image", "compl. image")}
"""The passivity target's three vision sources and the rows that realise each."""
IMAGE_SOURCES = ("vision_image", "predicted image", "compl. image")

CONTROLLERS = tuple(HAND_WRITTEN_CONTROLLERS)
"""Controller labels (:data:`agents.baselines.HAND_WRITTEN_CONTROLLERS`: residual agent + env kwargs)."""

QUICK = dict(sources=("oracle", "encoder", "vision none", "vision paper", "vision gauss 0.3", "predicted none",
                      "predicted paper", "compl. paper"), controllers=("zero", "tdpc"), seeds=2)


def make_wall() -> PlaneWall:
    """The ``controllers`` benchmark's wall: a floor 3 mm below the home centroid (K 2,000 N/m, b 2 N s/m)."""
    c = np.asarray(HOME_CENTROID_M, float)
    return PlaneWall(point_m=(c[0], c[1], c[2] - 0.003))


def _env(source: str, controller: str, device_errors: str, task, profile, episode_s: float,
         env_overrides: dict | None = None) -> MEPaMHapticEnv:
    kw = {**SOURCES[source], **controller_env_kwargs(controller), **(env_overrides or {})}
    return MEPaMHapticEnv(task=task, profile=profile, episode_length_s=episode_s, reset_noise_m=0.002,
                          reset_noise_rad=0.02, device_errors=device_errors, **kw)


def run_push(source: str, controller: str, device_errors: str, seed: int, episode_s: float,
             env_overrides: dict | None = None) -> dict:
    """One ramp push into the wall -> squared-error sums, energy created (J), steps, CPU time.
    ``env_overrides``: env kwargs over the source's and controller's (e.g. a ``PassivityParams`` as
    ``passivity_control``)."""
    env = _env(source, controller, device_errors, make_wall(), "ramp", episode_s, env_overrides)
    agent = make_controller(controller, env)
    u = env.unwrapped
    obs, info = env.reset(seed=seed)
    felt_prev = info["wrench_felt"]
    dt = u.dt
    energy, e_min, f_sq, m_sq, n = 0.0, 0.0, 0.0, 0.0, 0
    twist = np.zeros(6)
    start = np.ones(1, bool)
    cpu0 = time.process_time()
    done = False
    while not done:
        act, _ = agent.predict(obs, episode_start=start)
        start = np.zeros(1, bool)
        obs, _, term, trunc, info = env.step(act)
        done = term or trunc
        felt = info["wrench_felt"]
        u.physics.centroid_twist(twist)
        energy -= float(felt_prev @ twist) * dt
        felt_prev = felt
        e_min = min(e_min, energy)
        d = felt - info["wrench_ideal"]
        f_sq += float(d[:3] @ d[:3])
        m_sq += float(d[3:] @ d[3:])
        n += 1
    env.close()
    return dict(f_sq=f_sq, m_sq=m_sq, steps=n, created_j=max(0.0, -e_min), end_j=energy,
                terminated=bool(term), cpu_s=time.process_time() - cpu0)


def run_static(source: str, device_errors: str, seed: int, static_s: float) -> tuple[float, int]:
    """Sum of squared centroid errors (m^2) and their count, device at rest (module docstring)."""
    env = _env(source, "zero", device_errors, "free", "constant", static_s)
    u = env.unwrapped
    env.reset(seed=seed, options={"profile": _zero_push()})
    sq, n, a = 0.0, 0, np.zeros(6, np.float32)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(a)
        done = term or trunc
        if info["time_s"] > SETTLE_SKIP_S:
            c_true = u.physics.true_pose().centroid(u.params)
            e = u.source.vertices.mean(axis=0) - c_true
            sq += float(e @ e)
            n += 1
    env.close()
    return sq, n


def _zero_push():
    from mepam_env.haptics.profiles import ConstantForce
    return ConstantForce(force_n=(0.0, 0.0, 0.0))


def measure(sources, controllers, devices, seeds: int, episode_s: float, static_s: float, log=print) -> list[dict]:
    rows = []
    for dev in devices:
        for src in sources:
            if src in ENCODER_SOURCES and dev == "none":
                continue
            n_seeds = min(seeds, 2) if src in IMAGE_SOURCES else seeds
            sq = cnt = 0
            for s in range(n_seeds):
                a, b = run_static(src, dev, s, static_s)
                sq, cnt = sq + a, cnt + b
            static_rms = math.sqrt(sq / max(cnt, 1))
            for ctrl in controllers:
                eps = [run_push(src, ctrl, dev, s, episode_s) for s in range(n_seeds)]
                n = sum(e["steps"] for e in eps)
                row = dict(device=dev, source=src, controller=ctrl, seeds=n_seeds,
                           force_rmse_n=math.sqrt(sum(e["f_sq"] for e in eps) / n),
                           moment_rmse_nm=math.sqrt(sum(e["m_sq"] for e in eps) / n),
                           created_mj=max(e["created_j"] for e in eps) * 1e3,
                           created_mean_mj=float(np.mean([e["created_j"] for e in eps])) * 1e3,
                           static_rms_m=static_rms, terminated=sum(e["terminated"] for e in eps),
                           steps_per_cpu_s=n / max(sum(e["cpu_s"] for e in eps), 1e-9))
                rows.append(row)
                log(f"  {dev:8s} {src:20s} {ctrl:17s} F {row['force_rmse_n']:.3f} N  created "
                    f"{row['created_mj']:.3f} mJ  static {static_rms * 1e6:.1f} um")
    oracle = {(r["device"], r["controller"]): r["force_rmse_n"] for r in rows if r["source"] == "oracle"}
    for r in rows:
        o = oracle.get((r["device"], r["controller"]), oracle.get((r["device"], "zero"), math.nan))
        r["oracle_rmse_n"] = o
        r["bound_n"] = o + TRANSPARENCY_FACTOR * WALL_K_N_PER_M * r["static_rms_m"]
        r["transparent"] = r["force_rmse_n"] <= r["bound_n"]
        r["passive"] = r["created_mj"] <= PASSIVITY_TARGET_MJ
    return rows


COLS = (("device", "device", "s"), ("source", "source", "s"), ("controller", "controller", "s"),
        ("seeds", "seeds", "d"), ("force_rmse_n", "F RMSE (N)", ".3f"), ("moment_rmse_nm", "M RMSE (N m)", ".4f"),
        ("created_mj", "created max (mJ)", ".3f"), ("created_mean_mj", "created mean (mJ)", ".3f"),
        ("static_rms_m", "static RMS (um)", "um"), ("bound_n", "bound (N)", ".3f"),
        ("transparent", "transparency", "met"), ("passive", "<= 0.5 mJ", "met"), ("terminated", "term.", "d"),
        ("steps_per_cpu_s", "steps/CPU s", ",.0f"))


def _fmt(v, f):
    if f == "met":
        return "met" if v else "missed"
    if f == "um":
        return f"{v * 1e6:.1f}"
    if isinstance(v, float) and not math.isfinite(v):
        return "-"
    return format(v, f)


def passivity_summary(rows: list[dict]) -> list[str]:
    """Per device and controller: the largest energy created over each vision source's rows."""
    out = []
    for dev in sorted({r["device"] for r in rows}):
        for ctrl in dict.fromkeys(r["controller"] for r in rows):
            worst = {}
            for g, labels in PASSIVITY_GROUPS.items():
                vals = [r["created_mj"] for r in rows if r["device"] == dev and r["controller"] == ctrl
                        and r["source"] in labels]
                if vals:
                    worst[g] = min(vals), max(vals)
            if worst:
                met = all(hi <= PASSIVITY_TARGET_MJ for _, hi in worst.values())
                txt = ", ".join(f"{g}: {lo:.3f}-{hi:.3f} mJ" for g, (lo, hi) in worst.items())
                out.append(f"- device {dev}, {ctrl}: {txt} -> {'met' if met else 'missed'} "
                           f"(every row <= {PASSIVITY_TARGET_MJ} mJ)")
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help=f"sources {QUICK['sources']}, controllers "
                        f"{QUICK['controllers']}, {QUICK['seeds']} seeds")
    parser.add_argument("--sources", nargs="+", choices=list(SOURCES), default=None, metavar="SOURCE",
                        help=f"rows (default all: {', '.join(SOURCES)})")
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=None)
    parser.add_argument("--devices", nargs="+", choices=("none", "typical"), default=["none", "typical"])
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell (default 3, --quick 2; images 2)")
    parser.add_argument("--episode-s", type=float, default=1.5)
    parser.add_argument("--static-s", type=float, default=0.5)
    parser.add_argument("--out", default=None, help="also write the table as Markdown and CSV to this directory")


def run(args: argparse.Namespace) -> int:
    q = QUICK if args.quick else {}
    sources = list(args.sources or q.get("sources", SOURCES))
    if "oracle" not in sources:
        sources.insert(0, "oracle")  # the transparency bound needs it
    controllers = list(args.controllers or q.get("controllers", CONTROLLERS))
    seeds = args.seeds or q.get("seeds", 3)
    print(R.cpu_summary())
    print(f"passivity targets: {len(sources)} sources x {len(controllers)} controllers x devices {args.devices}, "
          f"{seeds} seeds, {args.episode_s:g} s ramp pushes, {args.static_s:g} s static runs")
    t0 = time.process_time()
    rows = measure(sources, controllers, args.devices, seeds, args.episode_s, args.static_s)
    headers = [h for _, h, _ in COLS]
    md = R.markdown_table(headers, [[_fmt(r[k], f) for k, _, f in COLS] for r in rows], align="lll" + "r" * 11)
    print("\n## Passivity and transparency per device x source x controller\n")
    print(md)
    print("\n## Passivity target (energy created at the user port, over the seeds' worst episode)\n")
    print("\n".join(passivity_summary(rows)))
    print(f"\nCPU time {time.process_time() - t0:.0f} s")
    if args.out:
        out = R.ensure_dir(args.out)
        R.write_text(out / "passivity_targets.md", md)
        R.write_csv(out / "passivity_targets.csv", [k for k, _, _ in COLS], [[r[k] for k, _, _ in COLS] for r in rows])
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.benchmark.passivity_targets",
                                     description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
