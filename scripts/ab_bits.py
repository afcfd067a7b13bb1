"""Bit-for-bit comparison of an older mepam_env (copied as package mepam_env_before into $AB_BEFORE_DIR,
default /tmp/ab, as for scripts/ab_speed.py) against this one: the same id, seed and random actions in both,
observations, rewards, felt wrenches and user-port energies compared exactly, resets included.

Set-up: git archive <before> mepam_env | tar -x -C /tmp/ab && mv /tmp/ab/mepam_env /tmp/ab/mepam_env_before
        (README figure: <before> = 9db0627, where MEPaM-Haptic-v1's entry point was make_env)
Run:    python scripts/ab_bits.py [id=MEPaM-Haptic-v1] [entry point in the old package=make_env] [steps=4000]
"""
import os
import sys
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.environ.get("AB_BEFORE_DIR", "/tmp/ab"))
warnings.filterwarnings("ignore", category=DeprecationWarning)
import gymnasium as gym
import numpy as np

import mepam_env  # noqa: F401  (registers the ids)
import mepam_env_before  # noqa: F401

env_id = sys.argv[1] if len(sys.argv) > 1 else "MEPaM-Haptic-v1"
entry = sys.argv[2] if len(sys.argv) > 2 else "make_env"
steps = int(sys.argv[3]) if len(sys.argv) > 3 else 4000
gym.register("MEPaMBefore-v1", entry_point=f"mepam_env_before.env:{entry}", max_episode_steps=2000)
for kw in ({}, {"noise": ("gaussian", 0.3)}, {"info_mode": "scalars"}, {"pose_source": "vision_predicted"}):
    a = gym.make(env_id, disable_env_checker=True, **kw)
    b = gym.make("MEPaMBefore-v1", disable_env_checker=True, **kw)
    rng = np.random.default_rng(1)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    same, episodes = bool(np.array_equal(oa, ob)), 0
    for _ in range(steps):
        act = rng.uniform(-1.0, 1.0, 6).astype(np.float32)
        oa, ra, ta, tra, ia = a.step(act)
        ob, rb, tb, trb, ib = b.step(act)
        same &= bool(np.array_equal(oa, ob) and ra == rb and (ta, tra) == (tb, trb)
                     and np.array_equal(ia["wrench_felt"], ib["wrench_felt"])
                     and ia["energy_user_port_j"] == ib["energy_user_port_j"])
        if ta or tra:
            a.reset()
            b.reset()
            episodes += 1
    print(f"{env_id} {kw}: bit-identical over {steps} steps ({episodes} resets): {same}")
