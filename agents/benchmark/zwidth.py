"""``zwidth`` mode: the passive region in the (virtual stiffness K, virtual damping B) plane.

Z-width (Colgate and Brown, 1994; DESIGN.md section 8), measured at the user port: for each
pose source x controller x hand impedance, the largest wall stiffness K that the loop renders
passively at a given virtual damping B. Derivation of the theoretical boundary, the measured
tables and the commands: ``docs/zwidth.md``.

Standard protocol (:class:`Protocol`, one point = one (K, B) pair, two episodes)
-------------------------------------------------------------------------------
A floor (:class:`~mepam_env.haptics.PlaneWall`, normal +z, stiffness K, damping B) ``gap_m``
(1 mm) below the start centroid (home pose, no reset noise, seed 0); zero residual unless the
controller says otherwise; the scripted hand (:class:`~mepam_env.haptics.profiles.PushIntoWall`,
down) pushes with ``F = min(3 N, K x 3 mm)`` (soft walls are not pushed deeper than 3 mm):

* **tap**: 0 -> F in 20 ms from t = 0.05 s, held 0.15 s, released; 0.6 s episode (a fast
  contact that rings and a release that returns the stored energy);
* **ramp push**: 0 -> F over 0.3 s from t = 0.05 s, held 0.35 s, released; 1.0 s episode.

Passive = in both episodes (a) the energy created at the user port,
``max(0, -min_t E(t))`` of ``info["energy_user_port_j"]``, is at most 2 % of the energy the push
stores, ``F^2 / 2K`` (at least 1 uJ; 4.5 uJ at 20 kN/m, 9 uJ at 100 N/m), (b) no sustained
oscillation: the RMS of the felt normal force about its mean over the last ``osc_window_s``
(0.1 s) of the ramp push's hold is at most 5 % of F, and (c) the episode was not terminated.
Oscillation RMS and energy are reported. The theory check (``tests/test_passivity.py``,
:mod:`.zwidth_theory`) uses a third episode, ``cycle`` (see :meth:`Protocol.episodes`).

Sweep: K on a log grid from 100 to 20,000 N/m (``--k-points``, 25 points: ratio 1.25 between
neighbours; ``--quick`` 9 points, ratio 1.94), searched by bisection on the grid index (the
passive set is taken to be ``K <= K_max``: 5-7 evaluations per curve instead of 25); B from
``--b-values`` (default 0, 1, 2, 5, 10, 20 N s/m) and the tied case ``B = K T / 2``.
Passivity controllers (the env's ``passivity_control`` when it exists) make every K passive by
adding damping: for them the table reports the transparency (force RMSE of the ramp push, felt
vs ideal) at each K of a coarse grid as well.

Outputs (``--out``, default ``results/zwidth``): ``zwidth.csv`` (every evaluated point),
``kmax.{md,csv}`` (largest passive K at the default B = 2 N s/m and at B = K T / 2 per source,
controller, hand), ``transparency.{md,csv}``, ``zwidth_<controller>_<hand>.png``
(:mod:`.zwidth_plots`), ``run.json`` (with the runtime).
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from agents.baselines import DampedInertiaResidual, ZeroResidual  # noqa: E402
from agents.paths import results_dir, results_help  # noqa: E402
from mepam_env.control.sources import POSE_SOURCES  # noqa: E402
from mepam_env.env import MEPaMHapticEnv  # noqa: E402
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall, make_profile  # noqa: E402
from mepam_env.sim import HandParams  # noqa: E402

from . import report as R  # noqa: E402
from .optional import has_image_extraction  # noqa: E402

CONTROL_DT_S = 1e-3
DEFAULT_B = 2.0
"""The default virtual damping of the benchmark walls (N s/m): ``PlaneWall``'s default, ``K T`` at 2 kN/m."""
K_RANGE = (100.0, 20000.0)

SOURCES: dict[str, dict] = {
    "oracle": {"pose_source": "oracle"},
    "encoder": {"pose_source": "encoder"},
    "vision none": {"pose_source": "vision", "noise": "none"},
    "vision paper": {"pose_source": "vision", "noise": "paper"},
    "vision gauss 0.3": {"pose_source": "vision", "noise": ("gaussian", 0.3)},
    "vision_image": {"pose_source": "vision_image"},
    "vision_filtered": {"pose_source": "vision_filtered"},
    "vision_fused": {"pose_source": "vision_fused"},
}
"""Label -> env kwargs; any other name registered in ``POSE_SOURCES`` is added as ``{pose_source: name}``."""
SLOW_SOURCES = ("vision_image",)
"""Rendered frames + extraction (~30 steps/s): the B = default curve only, 9 K points."""
QUICK_SOURCES = ("oracle", "encoder", "vision paper", "vision gauss 0.3")


def all_sources() -> dict[str, dict]:
    """:data:`SOURCES` plus every other registered pose source (e.g. latency-aware ones)."""
    out = dict(SOURCES)
    known = {kw["pose_source"] for kw in SOURCES.values()}
    for name in POSE_SOURCES:
        if name not in known:
            out[name] = {"pose_source": name}
    return out


def _damped_hand(k: float) -> HandParams:
    """Grip of stiffness ``k`` with the default hand's damping ratio (0.18 against 0.4 kg)."""
    return HandParams(hand_stiffness_n_per_m=k, hand_damping_ns_per_m=2.0 * 0.177 * math.sqrt(k * 0.4))


HANDS: dict[str, HandParams] = {
    "light": _damped_hand(150.0),
    "default": HandParams(),
    "firm": _damped_hand(2000.0),
}
"""Hand impedances: light grip 150 N/m (2.7 N s/m), default 500 N/m (5 N s/m), firm 2,000 N/m
(10 N s/m), all 0.4 kg (:class:`~mepam_env.sim.HandParams`)."""


def env_has_passivity_control() -> bool:
    """True when the env takes the ``passivity_control`` kwarg (another branch adds it)."""
    return "passivity_control" in inspect.signature(MEPaMHapticEnv.__init__).parameters


CONTROLLERS: dict[str, dict] = {
    "zero": {"agent": "zero", "env": {}},
    "damping": {"agent": "damping", "env": {}},
    "tdpc": {"agent": "zero", "env": {"passivity_control": "tdpc"}, "passivity": True},
}
"""Label -> residual agent, extra env kwargs, whether it is a passivity controller."""


def available_controllers() -> list[str]:
    return [c for c, spec in CONTROLLERS.items() if "passivity_control" not in spec["env"]
            or env_has_passivity_control()]


@dataclass(frozen=True)
class Protocol:
    """The standard protocol of the module docstring (SI units)."""

    gap_m: float = 0.001
    push_n: float = 3.0
    max_depth_m: float = 0.003
    t_start_s: float = 0.05
    tap_ramp_s: float = 0.02
    tap_hold_s: float = 0.15
    tap_episode_s: float = 0.6
    ramp_ramp_s: float = 0.3
    ramp_hold_s: float = 0.35
    ramp_episode_s: float = 1.0
    energy_tol_frac: float = 0.02
    energy_tol_min_j: float = 1e-6
    osc_window_s: float = 0.1
    osc_tol_frac: float = 0.05
    episode_names: tuple = ("tap", "ramp")
    cycle_hz: float = 4.0
    cycle_episode_s: float = 1.3

    def push_force_n(self, k: float) -> float:
        """The push (N): ``push_n``, or less on soft walls so that it holds ``max_depth_m`` at most."""
        return min(self.push_n, k * self.max_depth_m)

    def energy_tol_j(self, k: float) -> float:
        """Energy-created tolerance (J): ``energy_tol_frac`` of the energy the push stores, F^2 / 2K."""
        return max(self.energy_tol_min_j, self.energy_tol_frac * self.push_force_n(k) ** 2 / (2.0 * k))

    def episodes(self, k: float) -> dict[str, tuple[dict, float]]:
        """Name -> (profile name, its kwargs, episode length) on a wall of stiffness ``k``: the tap and the
        ramp push of the standard protocol, and ``cycle`` (the theory check's protocol, ``docs/zwidth.md``):
        a force ``F (1 - cos 2 pi f t) / 2`` on a wall at the start centroid (``gap_m = 0``), which
        loads and unloads it periodically without leaving contact."""
        f = self.push_force_n(k)
        base = {"peak_force_n": f, "t_start_s": self.t_start_s}
        half = (0.0, 0.0, -0.5 * f)
        return {"tap": ("push_into_wall", {**base, "ramp_s": self.tap_ramp_s, "hold_s": self.tap_hold_s},
                        self.tap_episode_s),
                "ramp": ("push_into_wall", {**base, "ramp_s": self.ramp_ramp_s, "hold_s": self.ramp_hold_s},
                         self.ramp_episode_s),
                "cycle": ("sine", {"force_n": half, "offset_n": half, "frequency_hz": self.cycle_hz,
                                   "phase_rad": -0.5 * math.pi}, self.cycle_episode_s)}


PROTOCOL = Protocol()


def wall(k: float, b: float, gap_m: float) -> PlaneWall:
    c = np.asarray(HOME_CENTROID_M, float)
    return PlaneWall(point_m=(c[0], c[1], c[2] - gap_m), normal=(0.0, 0.0, 1.0), stiffness_n_per_m=k,
                     damping_ns_per_m=b)


class Rig:
    """One env (source x controller x hand) reused for every (K, B) point: the wall and the
    profile are given to ``reset(options=...)``."""

    def __init__(self, source_kw: dict, controller: str, hand: HandParams, protocol: Protocol = PROTOCOL) -> None:
        spec = CONTROLLERS[controller]
        self.protocol = protocol
        longest = max(protocol.ramp_episode_s, protocol.tap_episode_s, protocol.cycle_episode_s)
        self.env = MEPaMHapticEnv(profile="push_into_wall", episode_length_s=longest,
                                  reset_noise_m=0.0, reset_noise_rad=0.0, hand=hand, info_mode="scalars",
                                  **source_kw, **spec["env"])
        u = self.env
        if spec["agent"] == "damping":
            s = u.action_scale
            self.agent = DampedInertiaResidual(u.action_space, residual_force_n=float(s[0]),
                                               residual_moment_nm=float(s[3]), control_dt_s=u.dt)
        else:
            self.agent = ZeroResidual(u.action_space)

    def episode(self, k: float, b: float, name: str, seed: int = 0) -> dict:
        """One protocol episode: per-step arrays of the felt / ideal normal force, E(t), time."""
        p = self.protocol
        prof_name, prof_kw, length = p.episodes(k)[name]
        env = self.env
        obs, info = env.reset(seed=seed, options={"task": wall(k, b, p.gap_m),
                                                  "profile": make_profile(prof_name, **prof_kw)})
        n = int(round(length / env.dt))
        t, felt, ideal, energy = (np.zeros(n) for _ in range(4))
        bound = 0.0
        state, start = None, np.ones(1, bool)
        terminated, steps = False, 0
        for i in range(n):
            a, state = self.agent.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.zeros(1, bool)
            obs, _, term, trunc, info = env.step(a)
            t[i], felt[i], ideal[i] = info["time_s"], info["wrench_felt"][2], info["wrench_ideal"][2]
            energy[i] = info["energy_user_port_j"]
            steps = i + 1
            if term:
                terminated = True
                break
        bound = env.user_port.rule_gap_j
        return {"t": t[:steps], "felt_n": felt[:steps], "ideal_n": ideal[:steps], "energy_j": energy[:steps],
                "terminated": terminated, "rule_gap_j": bound}

    def close(self) -> None:
        self.env.close()


def evaluate(rig: Rig, k: float, b: float) -> dict:
    """One (K, B) point of the protocol -> passive verdict and its numbers."""
    p = rig.protocol
    out = {"K": k, "B": b}
    created, bound, term = 0.0, 0.0, False
    for name in p.episode_names:
        ep = rig.episode(k, b, name)
        e = ep["energy_j"]
        c = float(max(0.0, -e.min())) if len(e) else math.nan
        out[f"created_{name}_mj"] = c * 1e3
        created, bound, term = max(created, c), max(bound, ep["rule_gap_j"]), term or ep["terminated"]
        if name == "ramp":
            t_end = p.t_start_s + p.ramp_ramp_s + p.ramp_hold_s
            w = (ep["t"] > t_end - p.osc_window_s) & (ep["t"] <= t_end)
            f = ep["felt_n"][w]
            out["osc_rms_n"] = float(np.sqrt(np.mean((f - f.mean()) ** 2))) if len(f) else math.nan
            push = (ep["t"] >= p.t_start_s) & (ep["t"] <= t_end)
            err = ep["felt_n"][push] - ep["ideal_n"][push]
            out["force_rmse_n"] = float(np.sqrt(np.mean(err ** 2))) if len(err) else math.nan
    out["created_mj"], out["rule_gap_mj"], out["terminated"] = created * 1e3, bound * 1e3, term
    out["tol_mj"] = p.energy_tol_j(k) * 1e3
    osc_ok = out.get("osc_rms_n", 0.0) <= p.osc_tol_frac * p.push_force_n(k)
    out["passive"] = bool(created <= p.energy_tol_j(k) and not term and osc_ok)
    return out


def k_grid(n: int) -> np.ndarray:
    """``n`` stiffnesses log-spaced over :data:`K_RANGE` (N/m)."""
    return np.geomspace(K_RANGE[0], K_RANGE[1], int(n))


def largest_passive_k(rig: Rig, grid: np.ndarray, b_of_k) -> tuple[float, list[dict]]:
    """Bisection on the grid index for the largest passive K (passive set assumed ``K <= K_max``).

    ``b_of_k(K)`` gives B. Returns (K_max, evaluated points); K_max = 0 when even the first grid
    point is not passive, ``grid[-1]`` when the last one is."""
    points: dict[int, dict] = {}

    def ok(i: int) -> bool:
        if i not in points:
            k = float(grid[i])
            points[i] = evaluate(rig, k, float(b_of_k(k)))
        return points[i]["passive"]

    lo, hi = 0, len(grid) - 1
    if not ok(lo):
        return 0.0, [points[i] for i in sorted(points)]
    if ok(hi):
        return float(grid[hi]), [points[i] for i in sorted(points)]
    while hi - lo > 1:  # invariant: lo passive, hi not
        mid = (lo + hi) // 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return float(grid[lo]), [points[i] for i in sorted(points)]


def b_label(b) -> str:
    return "K T/2" if b == "KT/2" else f"{float(b):g}"


def curve(rig: Rig, grid: np.ndarray, b) -> tuple[float, list[dict]]:
    """Largest passive K at a fixed B (N s/m) or at ``b == "KT/2"``."""
    fn = (lambda k: k * CONTROL_DT_S / 2.0) if b == "KT/2" else (lambda k: float(b))
    return largest_passive_k(rig, grid, fn)


__all__ = ["CONTROLLERS", "HANDS", "PROTOCOL", "Protocol", "Rig", "SOURCES", "all_sources", "curve", "evaluate",
           "k_grid", "largest_passive_k"]


# ---- command line ----------------------------------------------------------------------

KMAX_HEADERS = ("source", "controller", "hand", f"K_max at B = {DEFAULT_B:g} (N/m)", "K_max at B = K T/2 (N/m)",
                "evaluations")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=results_dir("zwidth"), help=results_help("zwidth"))
    parser.add_argument("--quick", action="store_true",
                        help=f"sources {', '.join(QUICK_SOURCES)}, default hand, B = {DEFAULT_B:g} and K T/2, "
                             "9 K points")
    parser.add_argument("--sources", nargs="+", default=None, metavar="SOURCE",
                        help="pose sources (default: all, incl. any other registered in POSE_SOURCES)")
    parser.add_argument("--controllers", nargs="+", default=None, metavar="CTRL",
                        help=f"controllers (default: those available of {', '.join(CONTROLLERS)})")
    parser.add_argument("--hands", nargs="+", default=None, choices=list(HANDS))
    parser.add_argument("--b-values", nargs="+", type=float, default=None,
                        help="virtual dampings (N s/m) of the curves (default 0 1 2 5 10 20; quick: 2)")
    parser.add_argument("--k-points", type=int, default=None, help="K grid points, 100..20,000 N/m (25; quick 9)")


def run(args: argparse.Namespace) -> int:
    from .zwidth_plots import plot_zwidth  # matplotlib only when plotting

    total = R.Stopwatch()
    out = R.ensure_dir(args.out)
    srcs = all_sources()
    sources = list(args.sources or (QUICK_SOURCES if args.quick else srcs))
    unknown = [s for s in sources if s not in srcs]
    if unknown:
        raise SystemExit(f"unknown sources {unknown}; valid: {list(srcs)}")
    notes = []
    if "vision_image" in sources and not has_image_extraction():
        sources.remove("vision_image")
        notes.append("vision_image skipped: mepam_env.vision.extraction is missing")
    controllers = list(args.controllers or (["zero", "damping"] if args.quick else available_controllers()))
    for c in controllers:
        if c not in available_controllers():
            raise SystemExit(f"controller {c!r} is not available here; valid: {available_controllers()}")
    hands = list(args.hands or (["default"] if args.quick else HANDS))
    b_values = list(args.b_values if args.b_values is not None else ([DEFAULT_B] if args.quick
                                                                     else [0.0, 1.0, 2.0, 5.0, 10.0, 20.0]))
    if DEFAULT_B not in b_values:
        b_values.append(DEFAULT_B)
    grid = k_grid(args.k_points or (9 if args.quick else 25))
    print(R.cpu_summary())
    print(f"zwidth: {len(sources)} sources x {len(controllers)} controllers x {len(hands)} hands; B = "
          f"{', '.join(f'{b:g}' for b in b_values)} and K T/2; {len(grid)} K points {grid[0]:g}..{grid[-1]:g} N/m")
    points, kmax_rows, transp = [], [], []
    for src in sources:
        slow = src in SLOW_SOURCES
        for ctrl in controllers:
            for hand in hands:
                cpu0 = time.process_time()
                with R.Stopwatch() as sw:
                    rig = Rig(srcs[src], ctrl, HANDS[hand])
                    g = k_grid(9) if slow else grid
                    row = {"source": src, "controller": ctrl, "hand": hand, "evaluations": 0}
                    for b in ([DEFAULT_B] if slow else b_values) + ([] if slow else ["KT/2"]):
                        k, pts = curve(rig, g, b)
                        row[f"kmax_{b_label(b)}"] = k
                        row["evaluations"] += len(pts)
                        points += [{"source": src, "controller": ctrl, "hand": hand, "curve": b_label(b), **p}
                                   for p in pts]
                    if CONTROLLERS[ctrl].get("passivity"):
                        for k in k_grid(5):
                            p = evaluate(rig, float(k), DEFAULT_B)
                            transp.append({"source": src, "controller": ctrl, "hand": hand, "K": float(k),
                                           "force_rmse_n": p["force_rmse_n"], "created_mj": p["created_mj"]})
                    rig.close()
                row["cpu_s"] = time.process_time() - cpu0
                kmax_rows.append(row)
                print(f"  {src} / {ctrl} / {hand}: K_max(B={DEFAULT_B:g}) = {row[f'kmax_{b_label(DEFAULT_B)}']:,.0f} N/m"
                      f", K_max(K T/2) = {row.get('kmax_K T/2', math.nan):,.0f} N/m ({row['evaluations']} points, "
                      f"{row['cpu_s']:.1f} s CPU, {sw.elapsed_s:.1f} s wall)")

    def fk(x) -> str:
        if x is None or not math.isfinite(x):
            return "-"
        return f"< {grid[0]:g}" if x == 0.0 else (f">= {x:,.0f}" if x >= grid[-1] else f"{x:,.0f}")

    md = R.markdown_table(KMAX_HEADERS, [[r["source"], r["controller"], r["hand"], fk(r[f"kmax_{b_label(DEFAULT_B)}"]),
                                          fk(r.get("kmax_K T/2", math.nan)), r["evaluations"]] for r in kmax_rows])
    print("\n## Largest passive K (user-port energy created <= 2 % of F^2/2K, no oscillation)\n")
    print(md)
    curve_keys = [k for k in kmax_rows[0] if k.startswith("kmax_")] if kmax_rows else []
    R.write_text(out / "kmax.md", md)
    R.write_csv(out / "kmax.csv", ["source", "controller", "hand", "evaluations", "cpu_s"] + curve_keys,
                [[r["source"], r["controller"], r["hand"], r["evaluations"], r["cpu_s"]]
                 + [r.get(k, "") for k in curve_keys] for r in kmax_rows])
    pkeys = ["source", "controller", "hand", "curve", "K", "B", "passive", "created_mj", "tol_mj", "created_tap_mj",
             "created_ramp_mj", "rule_gap_mj", "osc_rms_n", "force_rmse_n", "terminated"]
    R.write_csv(out / "zwidth.csv", pkeys, [[p.get(k, "") for k in pkeys] for p in points])
    if transp:
        tmd = R.markdown_table(("source", "controller", "hand", "K (N/m)", "force RMSE (N)", "created (mJ)"),
                               [[t["source"], t["controller"], t["hand"], f"{t['K']:,.0f}", f"{t['force_rmse_n']:.3f}",
                                 f"{t['created_mj']:.4f}"] for t in transp])
        print("\n## Passivity controllers: transparency (ramp push, B = 2 N s/m)\n")
        print(tmd)
        R.write_text(out / "transparency.md", tmd)
    pngs = plot_zwidth(kmax_rows, b_values, out)
    R.write_text(out / "run.json", json.dumps({
        "quick": bool(args.quick), "sources": sources, "controllers": controllers, "hands": hands,
        "b_values": b_values, "k_grid": list(map(float, grid)), "protocol": asdict(PROTOCOL), "notes": notes,
        "runtime_s": total.elapsed_s, "cpu_time_s": time.process_time(), "cpu": R.cpu_info()}, indent=2, default=str))
    for n in notes:
        print(f"- {n}")
    print(f"- plots: {', '.join(str(p) for p in pngs)}")
    print(f"- wrote kmax.{{md,csv}}, zwidth.csv, run.json to {out}; total run time {total.elapsed_s:.1f} s wall, "
          f"{time.process_time():.1f} s CPU")
    return 0
