"""Speed cost of the load-dependent device errors (belt, backlash: encoders; clearances: ``sim.play``).

Steps per CPU second (``time.thread_time``) of ``device_errors="none"`` against ``"typical"``,
measured in one process with interleaved batches (so a shared machine's load hits both alike):
the bare simulation (``MEPaMSim.step_clipped`` under a fixed torque, with and without the play)
and the env (``pose_source="encoder"``, zero action: encoders read twice per step). Reported as
ratios, the figure the brief asks for; absolute rates on a shared CPU are not comparable between
runs.
"""

from __future__ import annotations

import time

import numpy as np


def _rate(fn, steps: int) -> float:
    t = time.thread_time()
    fn(steps)
    return steps / max(time.thread_time() - t, 1e-9)


def step_cost(batches: int = 6, steps: int = 300, seed: int = 0) -> dict:
    """Median steps per CPU-s of each case and the ratios typical / none (module docstring)."""
    from mepam_env.device.errors import PRESETS
    from mepam_env.env.mepam_haptic import MEPaMHapticEnv
    from mepam_env.sim import MEPaMSim

    dev = PRESETS["typical"].sample(np.random.default_rng(seed))
    sims = {"none": MEPaMSim(), "typical": MEPaMSim(device=dev)}
    taus = {k: s.static_torques() for k, s in sims.items()}
    envs = {k: MEPaMHapticEnv(pose_source="encoder", device_errors=k) for k in ("none", "typical")}
    for e in envs.values():
        e.reset(seed=seed)

    def sim_run(k):
        def f(n):
            s, tau = sims[k], taus[k]
            for _ in range(n):
                s.step_clipped(tau)
        return f

    def env_run(k):
        def f(n):
            e = envs[k]
            a = np.zeros(6)
            for _ in range(n):
                _, _, term, trunc, _ = e.step(a)
                if term or trunc:
                    e.reset(seed=seed)
        return f

    rates = {f"{w}_{k}": [] for w in ("sim", "env") for k in ("none", "typical")}
    for _ in range(batches):
        for k in ("none", "typical"):
            rates[f"sim_{k}"].append(_rate(sim_run(k), steps))
            rates[f"env_{k}"].append(_rate(env_run(k), steps))
    for s in sims.values():
        s.close()
    for e in envs.values():
        e.close()
    out = {k: float(np.median(v)) for k, v in rates.items()}
    out["sim_ratio"] = out["sim_typical"] / out["sim_none"]
    out["env_ratio"] = out["env_typical"] / out["env_none"]
    return out


def step_cost_text(c: dict) -> str:
    return ("| what | none (steps / CPU-s) | typical (steps / CPU-s) | typical / none |\n|---|---|---|---|\n"
            f"| MEPaMSim.step_clipped | {c['sim_none']:.0f} | {c['sim_typical']:.0f} | {c['sim_ratio']:.3f} |\n"
            f"| env step (encoder source) | {c['env_none']:.0f} | {c['env_typical']:.0f} | {c['env_ratio']:.3f} |\n")
