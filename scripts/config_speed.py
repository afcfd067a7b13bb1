"""Speed of the env's other configurations against Reacher-v5 (the ``env`` benchmark's protocol,
:func:`agents.benchmark.env_speed.measure_speed`: interleaved every 250 steps, thread CPU time): the
pose sources that update every step, each with v2's integration (the default: ``implicitfast``) and
with v1's (``v1_sim_options()``: ``implicit``; ``scripts/integrator_tradeoff.py`` compares them), for
issue #15's 0.7x target.

Run:    python scripts/config_speed.py [steps=3000] [repeats=6]
"""
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")
import mepam_env
from agents.benchmark.env_speed import measure_speed
from mepam_env.env import v1_sim_options

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 6
v1 = v1_sim_options()
rows = [("default (vision, paper noise)", {}), ("pose_source=oracle", {"pose_source": "oracle"}),
        ("pose_source=encoder", {"pose_source": "encoder"}),
        ("default, v1's integration", {"sim_options": v1}),
        ("oracle, v1's integration", {"pose_source": "oracle", "sim_options": v1}),
        ("encoder, v1's integration", {"pose_source": "encoder", "sim_options": v1})]
res = measure_speed([dict(label=label, id=mepam_env.ENV_ID, kwargs=kw, steps=steps, repeats=repeats)
                     for label, kw in rows])
print(f"`python scripts/config_speed.py {steps} {repeats}`\n")
print("| configuration | steps/CPU-s | Reacher-v5 steps/CPU-s | ratio (median, min-max) |\n|---|---:|---:|---:|")
for r in res:
    print(f"| {r['config']} | {r['steps_per_s']:,.0f} | {r['reference_steps_per_s']:,.0f} | "
          f"{r['ratio']:.3f} ({r['ratio_min']:.3f}-{r['ratio_max']:.3f}) |")
