"""MuJoCo's own stage timers (``MjData.timer``) inside the env loop, for v2's integration and v1's, and
the island check behind ``mjDSBL_ISLAND``.

* Stage times: a default env (and one with ``v1_sim_options()``) runs ``steps`` random-action steps
  after a 1,000-step warm-up; the table is the mean time per call of each timer MuJoCo recorded
  (``mjTIMER_ADVANCE`` is the integrator's stage: ``implicit`` adds the Coriolis derivative there).
  These are in-context times (the rest of the step leaves the caches cold), so they exceed
  ``mj_step`` timed alone.
* Islands: ``steps`` random-torque steps of ``MEPaMSim`` with island discovery off (the model's setting)
  and on; the largest ``|qpos|`` difference (0: the same bits) and the island counts.

Run:    python scripts/mj_stage_times.py [steps=3000]
"""
import os
import sys
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")
import gymnasium as gym
import mujoco
import numpy as np

import mepam_env
from mepam_env.env import v1_sim_options
from mepam_env.sim import MEPaMSim

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
warnings.filterwarnings("ignore", category=DeprecationWarning)


def stage_times(kwargs: dict) -> dict[str, float]:
    env = gym.make(mepam_env.ENV_ID, disable_env_checker=True, **kwargs)
    env.reset(seed=0)
    d = env.unwrapped.sim.data
    acts = np.random.default_rng(0).uniform(-1.0, 1.0, (1000 + steps, 6)).astype(np.float32)
    for k, a in enumerate(acts):
        if k == 1000:
            for t in d.timer:
                t.duration, t.number = 0.0, 0
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    out = {mujoco.mjtTimer(i).name.removeprefix("mjTIMER_"): d.timer[i].duration / d.timer[i].number * 1e6
           for i in range(int(mujoco.mjtTimer.mjNTIMER)) if d.timer[i].number}
    env.close()
    return out


v2, v1 = stage_times({}), stage_times({"sim_options": v1_sim_options()})
print(f"`python scripts/mj_stage_times.py {steps}`\n")
print("| MuJoCo timer | v2: implicitfast, 1e-4 (us per call) | v1: implicit, 1e-5 (us per call) |")
print("|---|---:|---:|")
for name in v2:
    print(f"| {name} | {v2[name]:.2f} | {v1.get(name, float('nan')):.2f} |")

torques = np.random.default_rng(0).normal(0.0, 0.05, (steps, 6))
final, islands = [], []
for discover in (False, True):
    sim = MEPaMSim()
    if discover:
        sim.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    for t in torques:
        sim.step(t)
    final.append(sim.data.qpos.copy())
    islands.append(int(sim.data.nisland))
print(f"\nislands: {steps} random-torque steps with discovery off / on: max |qpos difference| = "
      f"{np.abs(final[0] - final[1]).max():.3g}, nisland {islands[0]} / {islands[1]}")
