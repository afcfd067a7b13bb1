"""A/B of the env step in one process: an older mepam_env (copied as package mepam_env_before into
$AB_BEFORE_DIR, default /tmp/ab) against this one, interleaved with Reacher-v5, thread CPU time.

Set-up: git archive <before> mepam_env | tar -x -C /tmp/ab && mv /tmp/ab/mepam_env /tmp/ab/mepam_env_before
        (README figures: <before> = 9dd66a2 for the compiled env kernels, 42da636 for the compiled control
        step, profiles and port energy)
Run:    python scripts/ab_speed.py '{}' 2000 6      (env kwargs as JSON, steps, repeats)
"""
import json, os, statistics, sys, time
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.environ.get("AB_BEFORE_DIR", "/tmp/ab"))
import gymnasium as gym, numpy as np
import mepam_env, mepam_env_before
gym.register("MEPaMBefore-v1", entry_point="mepam_env_before.env:make_env", max_episode_steps=2000)
kw = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}  # env kwargs as JSON, e.g. '{"obs_mode": "state"}'
n = int(sys.argv[2]) if len(sys.argv) > 2 else 2000
reps = int(sys.argv[3]) if len(sys.argv) > 3 else 6
envs = {"before": gym.make("MEPaMBefore-v1", disable_env_checker=True, **kw),
        "after": gym.make(mepam_env.ENV_ID, disable_env_checker=True, **kw),
        "reacher": gym.make("Reacher-v5", disable_env_checker=True)}
for e in envs.values(): e.reset(seed=0); e.action_space.seed(0)
def loop(e, n):
    s = e.action_space.sample
    t0 = time.thread_time()
    for _ in range(n):
        _, _, te, tr, _ = e.step(s())
        if te or tr: e.reset()
    return n / (time.thread_time() - t0)
for e in envs.values(): loop(e, 300)
rows = []
for r in range(reps):
    sps = {k: loop(e, n) for k, e in envs.items()}
    rows.append(sps)
    print(f"rep {r}: " + " ".join(f"{k} {v:,.0f}" for k, v in sps.items()) +
          f" | before/R {sps['before']/sps['reacher']:.3f} after/R {sps['after']/sps['reacher']:.3f} after/before {sps['after']/sps['before']:.3f}", flush=True)
med = lambda f: statistics.median(f(x) for x in rows)
print(f"{kw}: median before/Reacher {med(lambda x: x['before']/x['reacher']):.3f}, after/Reacher {med(lambda x: x['after']/x['reacher']):.3f}, after/before {med(lambda x: x['after']/x['before']):.3f}")
