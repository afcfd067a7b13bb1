"""Two fixed costs of the env step on this machine (thread CPU time): a numba call with 3 against 27
array arguments (the unboxing of each argument), and MuJoCo's mj_step of the env's model alone.

Run:    python scripts/call_costs.py [calls=20000]
"""
import os, sys, time

os.environ.setdefault("MUJOCO_GL", "egl")
import gymnasium as gym
import mujoco
import numpy as np
from numba import njit

import mepam_env

n = int(sys.argv[1]) if len(sys.argv) > 1 else 20000


@njit
def three(a0, a1, a2):
    return a0[0] + a2[0]


@njit
def twenty_seven(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15, a16, a17, a18, a19, a20,
                 a21, a22, a23, a24, a25, a26):
    return a0[0] + a26[0]


x = [np.zeros(6) for _ in range(27)]
for f, args in ((three, x[:3]), (twenty_seven, x)):
    f(*args)
    t0 = time.thread_time()
    for _ in range(n):
        f(*args)
    print(f"numba call, {len(args)} array arguments: {(time.thread_time() - t0) / n * 1e6:.2f} us")
env = gym.make(mepam_env.ENV_ID, disable_env_checker=True)
env.reset(seed=0)
sim = env.unwrapped.sim
m, d = sim.model, sim.data
steps = max(n // 10, 100)
t0 = time.thread_time()
for _ in range(steps):
    mujoco.mj_step(m, d)
print(f"mj_step of the env's model (nv {m.nv}, {m.neq} equality constraints): "
      f"{(time.thread_time() - t0) / steps * 1e6:.1f} us")
