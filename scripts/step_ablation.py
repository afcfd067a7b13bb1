"""Where the default env step's time goes *in context*: each part's cost measured as the CPU time it
saves when it is left out, against the full step and Reacher-v5, all interleaved in one process.

``--profile-steps`` of ``python -m agents.benchmark env`` times each callee in place, but on this
2-core VM a part costs about twice in the loop what it costs alone (MuJoCo's step: 37 us alone,
52 us in the env by ``MjData.timer``: the caches are cold after the rest of the step). Leaving a part
out measures what it really costs the loop. Variants (each a fresh default env, seed 0, with one
part replaced on the unwrapped env; a measurement only, the results are no longer the env's):

* ``camera frames``: ``source.update`` keeps the estimate held (no 250 Hz frame: line model,
  estimate, integrity test, tracking gate);
* ``info dict``: ``env._info`` returns an empty dict;
* ``user-port energy``: ``user_port.sample_physics`` does nothing;
* ``user profile``: ``scenario.apply`` does nothing (the hand's wrench stays as it was);
* ``v1's integration``: ``v1_sim_options()`` (MuJoCo's ``implicit`` integrator, 1e-5 N m s/rad passive
  damping) instead of v2's ``implicitfast`` and 1e-4 (``scripts/integrator_tradeoff.py``), alone and
  without the camera frames.

Every env (full, each variant, Reacher-v5) runs the same actions, alternating in blocks of ``block``
steps (the ``env`` benchmark's protocol); per repeat, a variant's saving is ``full - variant`` in CPU
us per step and its ratio to Reacher-v5 is with ``action_space.sample()`` timed into both loops as in
the benchmark (the measured sample cost is added to both). Medians over the repeats.

Run:    python scripts/step_ablation.py [repeats=8] [steps per repeat=1000] [block=250]
"""
import os
import statistics
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
import gymnasium as gym
import numpy as np

import mepam_env
from mepam_env.env import v1_sim_options

repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 8
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
block = int(sys.argv[3]) if len(sys.argv) > 3 else 250


def keep_estimate(u):
    u.source.update = lambda t_s, truth, q, sim=None: None


def no_info(u):
    u._info = lambda *a, **k: {}


def no_port(u):
    u.user_port.sample_physics = lambda physics: None


def no_profile(u):
    u.scenario.apply = lambda t_s, sim: None


VARIANTS = (("full step", {}, None), ("without camera frames", {}, keep_estimate), ("without info dict", {}, no_info),
            ("without user-port energy", {}, no_port), ("without user profile", {}, no_profile),
            ("v1's integration (implicit, 1e-5 passive damping)", {"sim_options": v1_sim_options()}, None),
            ("without camera frames, v1's integration", {"sim_options": v1_sim_options()}, keep_estimate))


def make(env_id, kwargs, patch):
    env = gym.make(env_id, disable_env_checker=True, **kwargs)
    env.reset(seed=0)
    if patch is not None:
        patch(env.unwrapped)
    return env


def run_block(env, actions):
    t0 = time.thread_time()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return time.thread_time() - t0


def sample_us(env, n=5000):
    env.action_space.seed(0)
    s = env.action_space.sample
    t0 = time.thread_time()
    for _ in range(n):
        s()
    return (time.thread_time() - t0) / n * 1e6


rng = np.random.default_rng(0)
envs = [make(mepam_env.ENV_ID, kw, patch) for _, kw, patch in VARIANTS]
reacher = make("Reacher-v5", {}, None)
acts = rng.uniform(-1.0, 1.0, (block, 6)).astype(np.float32)
acts_r = acts[:, :2].copy()
for e in envs:
    run_block(e, acts)
run_block(reacher, acts_r)
per = {label: [] for label, _, _ in VARIANTS}
per_r, samp, samp_r = [], [], []
for _ in range(repeats):
    t = [0.0] * len(envs)
    t_r = 0.0
    for _ in range(max(1, steps // block)):
        for k, e in enumerate(envs):
            t[k] += run_block(e, acts)
        t_r += run_block(reacher, acts_r)
    n = max(1, steps // block) * block
    for (label, _, _), tk in zip(VARIANTS, t):
        per[label].append(tk / n * 1e6)
    per_r.append(t_r / n * 1e6)
    samp.append(sample_us(envs[0]))
    samp_r.append(sample_us(reacher))

med = statistics.median
full = per["full step"]
s_m, s_r = med(samp), med(samp_r)
print(f"`python scripts/step_ablation.py {repeats} {steps} {block}`\n")
print(f"Reacher-v5 step {med(per_r):.1f} us, action_space.sample() {s_r:.1f} us (MEPaM's {s_m:.1f} us)\n")
print("| variant | CPU us per step | saves (us) | ratio to Reacher-v5 |")
print("|---|---:|---:|---:|")
for label, _, _ in VARIANTS:
    v = per[label]
    saves = med([a - b for a, b in zip(full, v)])
    r = med([(rr + sr) / (x + sm) for x, rr, sm, sr in zip(v, per_r, samp, samp_r)])
    print(f"| {label} | {med(v):.1f} | "
          f"{'-' if label == 'full step' else f'{saves:.1f}'} | {r:.3f} |")
