"""The integration choice (``SimOptions.integrator`` and ``passive_damping_nms``): its cost in the env step
against what it does to the energy figures the passivity work rests on (issue #15 asks for speed, issue #10
for <= 0.5 mJ). v1 integrated with ``implicit`` and 1e-5 N m s/rad, v2 with ``implicitfast`` and 1e-4.

For each integrator and passive damping (``CONFIGS``):

* ``mj_step`` of the model alone (thread CPU us, the env's model, best of 5 blocks);
* the default env's steps per CPU second against Reacher-v5, interleaved
  (:func:`agents.benchmark.env_speed.measure_speed`, the ``env`` benchmark's protocol);
* energy created by the simulation itself: the largest one-step rise of the mechanical energy
  (:meth:`MEPaMSim.energy`) in a 2 s zero-torque fall from home (motors off, joint damping on: every
  rise is an integration error; ``tests/test_sim.py`` asserts <= 1e-9 J for the default);
* energy created at the user port (``info["energy_created_user_port_j"]``) by the oracle source
  on a 2 s ramp push into the wall (exact pose: any energy created is the simulation's).

Run:    python scripts/integrator_tradeoff.py [steps=2000] [repeats=4]
"""
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")
import gymnasium as gym
import mujoco
import numpy as np

import mepam_env
from agents.benchmark.env_speed import measure_speed
from mepam_env.sim import MEPaMSim, SimOptions

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 4
CONFIGS = (("implicit, 1e-5 (v1)", "implicit", 1e-5), ("implicitfast, 1e-5", "implicitfast", 1e-5),
           ("Euler, 1e-5", "Euler", 1e-5), ("implicitfast, 1e-4 (v2 default)", "implicitfast", 1e-4),
           ("implicit, 1e-4", "implicit", 1e-4), ("Euler, 1e-4", "Euler", 1e-4))
"""(label, integrator, passive_damping_nms): v1's integration, v2's, and the neighbours of each."""


def mj_step_us(opts: SimOptions) -> float:
    sim = MEPaMSim(options=opts)
    m, d = sim.model, sim.data
    best = float("inf")
    for _ in range(5):
        mujoco.mj_resetData(m, d)
        sim.reset()
        t0 = time.thread_time()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        best = min(best, (time.thread_time() - t0) / steps * 1e6)
    return best


def fall_rise_where(opts: SimOptions) -> str:
    """Where the zero-torque fall's largest one-step rise happens: the step, the three fastest joints and
    the joints at a limit then."""
    sim = MEPaMSim(options=opts)
    m, d = sim.model, sim.data
    name = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i])) for i in range(m.nv)]
    e0, best = sim.energy(), (-float("inf"), 0, "", "")
    for k in range(2000):
        sim.step(np.zeros(6))
        e1 = sim.energy()
        if e1 - e0 > best[0]:
            fast = ", ".join(f"{name[i]} {d.qvel[i]:+.1f} rad/s" for i in np.argsort(-np.abs(d.qvel))[:3])
            lim = ", ".join(name[int(m.jnt_dofadr[d.efc_id[r]])] for r in range(d.nefc)
                            if d.efc_type[r] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
            best = (e1 - e0, k, fast, lim)
        e0 = e1
    return f"{best[0] * 1e3:.3f} mJ at step {best[1]}; fastest: {best[2]}; at a limit: {best[3] or 'none'}"


def fall_rise_mj(opts: SimOptions) -> float:
    sim = MEPaMSim(options=opts)
    e = [sim.energy()]
    for _ in range(2000):
        sim.step(np.zeros(6))
        e.append(sim.energy())
    return max(0.0, float(np.diff(e).max())) * 1e3


def port_created_mj(opts: SimOptions) -> float:
    env = gym.make(mepam_env.ENV_ID, disable_env_checker=True, pose_source="oracle", task="wall", profile="ramp",
                   episode_length_s=2.0, sim_options=opts)
    env.reset(seed=5)
    zero = np.zeros(6, np.float32)
    info = {}
    for _ in range(2000):
        _, _, term, trunc, info = env.step(zero)
        if term or trunc:
            break
    env.close()
    return info["energy_created_user_port_j"] * 1e3


rows = []
for name, integrator, damping in CONFIGS:
    opts = SimOptions(integrator=integrator, passive_damping_nms=damping)
    speed = measure_speed([dict(label=name, id=mepam_env.ENV_ID, kwargs={"sim_options": opts}, steps=steps,
                                repeats=repeats)])[0]
    rows.append((name, mj_step_us(opts), speed["steps_per_s"], speed["ratio"], speed["ratio_min"],
                 speed["ratio_max"], fall_rise_mj(opts), port_created_mj(opts)))

print(f"`python scripts/integrator_tradeoff.py {steps} {repeats}`\n")
print("| integrator, passive damping (N m s/rad) | mj_step alone (us) | env steps/CPU-s | ratio to Reacher-v5 (median, min-max) | "
      "largest energy rise per step, zero-torque fall (mJ) | energy created at the user port, oracle ramp (mJ) |")
print("|---|---:|---:|---:|---:|---:|")
for name, us, sps, r, lo, hi, rise, port in rows:
    print(f"| {name} | {us:.1f} | {sps:,.0f} | {r:.3f} ({lo:.3f}-{hi:.3f}) | {rise:.4f} | {port:.4f} |")
for name, integrator, damping in CONFIGS[:2]:
    print(f"\n{name}: the fall's largest rise {fall_rise_where(SimOptions(integrator=integrator, passive_damping_nms=damping))}")
