"""The Z-width protocol of :mod:`.zwidth` (``docs/zwidth.md``): sources, controllers, hands, the
:class:`Protocol`, one env per source x controller x hand (:class:`Rig`), the passive verdict of one
(K, B) point (:func:`evaluate`) and the bisection for the largest passive K (:func:`curve`)."""

from __future__ import annotations

import inspect
import math
import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from agents.baselines import make_controller  # noqa: E402
from mepam_env.control.predicted import PredictedPose, PredictorParams  # noqa: E402
from mepam_env.control.sources import POSE_SOURCES  # noqa: E402
from mepam_env.env import MEPaMHapticEnv  # noqa: E402
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall, make_profile  # noqa: E402
from mepam_env.sim import HandParams  # noqa: E402
from .source_table import pick  # noqa: E402


CONTROL_DT_S = 1e-3
DEFAULT_B = 2.0
"""The default virtual damping of the benchmark walls (N s/m): ``PlaneWall``'s default, ``K T`` at 2 kN/m."""
K_RANGE = (100.0, 20000.0)

SOURCES: dict[str, dict] = pick("oracle", "encoder", "vision none", "vision paper", "vision gauss 0.3",
                                "vision_image", "vision_filtered", "vision_fused", "predicted none", "predicted paper",
                                "predicted gauss 0.3", "predicted image", "compl. paper", "compl. gauss 0.3",
                                "compl. image")
"""Label -> env kwargs; any other name registered in ``POSE_SOURCES`` is added as ``{pose_source: name}``."""
SLOW_SOURCES = ("vision_image", "predicted image", "compl. image")
"""Rendered frames + extraction (~30 steps/s): the B = default curve only, 9 K points."""
QUICK_SOURCES = ("oracle", "encoder", "vision paper", "vision gauss 0.3")
ENCODER_SOURCES = ("encoder", "vision_fused", "compl. paper", "compl. gauss 0.3", "compl. image")
"""Rows that read the encoders: with exact encoders they are trivially the encoder source, so they also run
with ``device_errors="typical"`` (``--device-errors``)."""
VISION_ONLY_SOURCES = ("vision none", "vision paper", "vision gauss 0.3", "vision_image", "vision_filtered",
                       "predicted none", "predicted paper", "predicted gauss 0.3", "predicted image")
"""Rows whose pose comes from the camera alone (the Z-width target's candidates)."""
ENCODER_BOUNDARY_K = (2742.0, 6632.0)
"""The first K of the 25-point grid (N/m) where the encoder source is no longer passive at B = 2 N s/m: zero
residual (2,742) and damping residual (6,632) (``docs/zwidth.md``); passivity controllers report their
transparency there too."""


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
    "tdpc+damping": {"agent": "damping", "env": {"passivity_control": "tdpc"}, "passivity": True},
}
"""Label -> residual agent, extra env kwargs, whether it is a passivity controller. ``tdpc+damping`` is
the benchmarks' best hand-written controller (``agents.baselines``' ``tdpc+handwritten``)."""


def make_agent(spec: dict, env: MEPaMHapticEnv):
    """The residual agent of a :data:`CONTROLLERS` entry for ``env``: ``agents.baselines.make_controller``'s
    (the damping residual is its ``handwritten``, with the env's action scales and rate)."""
    return make_controller("handwritten" if spec["agent"] == "damping" else "zero", env)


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

    def __init__(self, source_kw: dict, controller: str, hand: HandParams, protocol: Protocol = PROTOCOL,
                 device_errors: str = "none", predictor: PredictorParams | None = None) -> None:
        """``predictor``: rebuild a ``vision*_predicted`` source with these :class:`PredictorParams`
        (same camera source and measurement std; e.g. ``lead_s``)."""
        spec = CONTROLLERS[controller]
        self.protocol = protocol
        longest = max(protocol.ramp_episode_s, protocol.tap_episode_s, protocol.cycle_episode_s)
        self.env = MEPaMHapticEnv(profile="push_into_wall", episode_length_s=longest,
                                  reset_noise_m=0.0, reset_noise_rad=0.0, hand=hand, info_mode="scalars",
                                  device_errors=device_errors, **source_kw, **spec["env"])
        u = self.env
        if predictor is not None:
            src = u.source
            if not isinstance(src, PredictedPose):
                raise ValueError(f"predictor needs a vision*_predicted source, got {source_kw!r}")
            u.source = PredictedPose(src.inner, src.measurement_std_m_rad, predictor, src.name)
        self.agent = make_agent(spec, u)

    def episode(self, k: float, b: float, name: str, seed: int = 0, record: tuple[str, ...] = ()) -> dict:
        """One protocol episode: per-step arrays of the felt / ideal normal force, E(t), time, and of
        each scalar ``info`` key in ``record`` (under its own name)."""
        p = self.protocol
        prof_name, prof_kw, length = p.episodes(k)[name]
        env = self.env
        obs, info = env.reset(seed=seed, options={"task": wall(k, b, p.gap_m),
                                                  "profile": make_profile(prof_name, **prof_kw)})
        n = int(round(length / env.dt))
        t, felt, ideal, energy = (np.zeros(n) for _ in range(4))
        extra = {key: np.zeros(n) for key in record}
        bound = 0.0
        state, start = None, np.ones(1, bool)
        terminated, steps = False, 0
        for i in range(n):
            a, state = self.agent.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.zeros(1, bool)
            obs, _, term, trunc, info = env.step(a)
            t[i], felt[i], ideal[i] = info["time_s"], info["wrench_felt"][2], info["wrench_ideal"][2]
            energy[i] = info["energy_user_port_j"]
            for key, arr in extra.items():
                arr[i] = info[key]
            steps = i + 1
            if term:
                terminated = True
                break
        bound = env.user_port.rule_gap_j
        return {"t": t[:steps], "felt_n": felt[:steps], "ideal_n": ideal[:steps], "energy_j": energy[:steps],
                "terminated": terminated, "rule_gap_j": bound, **{key: arr[:steps] for key, arr in extra.items()}}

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


def ramp_push(source_kw: dict, controller: str, seed: int = 5, episode_s: float = 1.5) -> dict:
    """The controllers benchmark's ramp push (its ``wall`` task: floor 3 mm below the home centroid,
    K = 2,000 N/m, B = 2 N s/m; ``ramp`` profile; reset noise 2 mm / 0.02 rad) for one seed: energy
    created at the user port, E at the end, force RMSE (felt vs ideal)."""
    from .controllers import RESET_NOISE, make_task

    spec = CONTROLLERS[controller]
    env = MEPaMHapticEnv(task=make_task("wall"), profile="ramp", episode_length_s=episode_s, info_mode="scalars",
                         hand=HANDS["default"], **source_kw, **spec["env"], **RESET_NOISE)
    agent = make_agent(spec, env)
    obs, info = env.reset(seed=seed)
    state, start, sq, n = None, np.ones(1, bool), 0.0, 0
    for _ in range(int(round(episode_s / env.dt))):
        a, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, bool)
        obs, _, term, _, info = env.step(a)
        sq += float(np.sum((info["wrench_felt"][:3] - info["wrench_ideal"][:3]) ** 2))
        n += 1
        if term:
            break
    env.close()
    return {"created_mj": info["energy_created_user_port_j"] * 1e3, "end_mj": info["energy_user_port_j"] * 1e3,
            "force_rmse_n": math.sqrt(sq / max(n, 1)), "terminated": bool(term)}


def b_label(b) -> str:
    return "K T/2" if b == "KT/2" else f"{float(b):g}"


def curve(rig: Rig, grid: np.ndarray, b) -> tuple[float, list[dict]]:
    """Largest passive K at a fixed B (N s/m) or at ``b == "KT/2"``."""
    fn = (lambda k: k * CONTROL_DT_S / 2.0) if b == "KT/2" else (lambda k: float(b))
    return largest_passive_k(rig, grid, fn)


__all__ = ["CONTROLLERS", "DEFAULT_B", "ENCODER_BOUNDARY_K", "ENCODER_SOURCES", "HANDS", "PROTOCOL", "Protocol",
           "QUICK_SOURCES", "Rig", "SLOW_SOURCES", "SOURCES", "VISION_ONLY_SOURCES", "all_sources",
           "available_controllers", "b_label", "curve", "evaluate", "k_grid",
           "largest_passive_k", "ramp_push"]


