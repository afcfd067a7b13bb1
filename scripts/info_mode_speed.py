"""Steps/s of a DummyVecEnv(4) of MEPaM-Haptic-v0 (as agents.train builds it: Monitor) per info variant.

    python scripts/info_mode_speed.py [--steps 1500] [--repeats 3]

Variants: ``info_mode="full"``, ``info_mode="scalars"``, and each with :class:`agents.runs.SlimInfo`
(only :data:`agents.runs.TRAIN_INFO_KEYS`). Random actions; the variants are timed in turn,
repeat by repeat; best of the repeats. Timed in CPU time of this process (``time.process_time``),
so that other jobs on a shared machine do not count (wall time is printed alongside).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from agents.runs import make_single_env  # noqa: E402

VARIANTS = {"full": ("full", False), "scalars": ("scalars", False), "full + SlimInfo": ("full", True),
            "scalars + SlimInfo": ("scalars", True)}


def build(info_mode: str, slim: bool, n_envs: int = 4) -> DummyVecEnv:
    fns = [lambda i=i: make_single_env("MEPaM-Haptic-v0", {"info_mode": info_mode}, seed=i, slim_info=slim)
           for i in range(n_envs)]
    venv = DummyVecEnv(fns)
    venv.seed(0)
    venv.reset()
    return venv


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1500, help="vec steps per repeat")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    envs = {k: build(*v) for k, v in VARIANTS.items()}
    rng = np.random.default_rng(0)
    best = {k: 0.0 for k in envs}
    wall = {k: 0.0 for k in envs}
    for _ in range(args.repeats):
        for k, venv in envs.items():
            acts = rng.uniform(-1, 1, (args.steps, venv.num_envs, 6)).astype(np.float32)
            t0, w0 = time.process_time(), time.perf_counter()
            for a in acts:
                venv.step(a)
            best[k] = max(best[k], args.steps * venv.num_envs / (time.process_time() - t0))
            wall[k] = max(wall[k], args.steps * venv.num_envs / (time.perf_counter() - w0))
    print("| info variant (DummyVecEnv(4), Monitor) | env steps per CPU s | vs full | env steps per wall s |")
    print("|---|---:|---:|---:|")
    for k, v in best.items():
        print(f"| {k} | {v:,.0f} | {v / best['full']:.2f} | {wall[k]:,.0f} |")


if __name__ == "__main__":
    main()
