"""The passivity boundary of the env's wall rendering, from the model (derivation: ``docs/zwidth.md``).

Along the push direction the device is a mass ``m`` with physical damping ``b``; the wall force
applied over physics step ``j`` is ``-K x - B v`` of a sample that is exact (encoder rates through
``J``) but ``lag_steps`` physics steps old (the env reads MuJoCo's derived quantities after
``mj_step``, which still belong to the state at the step's start: one step). The physics step equals
the control period, so the zero-order hold adds no delay of its own (a force held over one
semi-implicit Euler step is what the integrator does anyway; ``F_j = -K x_j`` is conservative for
it). The rendered impedance ``(B + K / j w) e^{-j w d}``, ``d = lag_steps T``, has real part
``B cos(w d) - K sin(w d) / w``; at the frequencies a push excites (``w d << 1``) the port is
passive when

    b + B > K d,   i.e.   K_max = (b + B) / d.

(``d = T / 2`` would be the continuous-time ZOH alone, DESIGN.md 8's rough ``b + B > K T / 2``.)
"""

from __future__ import annotations

import mujoco
import numpy as np

from mepam_env.pose import Pose
from mepam_env.sim import MEPaMSim


def physical_damping_ns_per_m(sim: MEPaMSim, pose: Pose, direction=(0.0, 0.0, 1.0), h_m: float = 1e-6) -> float:
    """Damping (N s/m) the model's joints put on a handle moving along ``direction`` at ``pose``:
    ``qdot^T diag(dof_damping) qdot`` for the joint-velocity field of a unit handle velocity
    (central difference of the assembled poses, ``mj_differentiatePos``; the hand moves with the
    handle). Leaves the simulator at ``pose``."""
    m, d = sim.model, sim.data
    e = np.asarray(direction, float) / np.linalg.norm(direction)
    qs = []
    for s in (-1.0, 1.0):
        sim.set_pose(Pose(pose.position + s * h_m * e, pose.rotation))
        qs.append(d.qpos.copy())
    qdot = np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, qdot, 2.0 * h_m, qs[0], qs[1])
    sim.set_pose(pose)
    return float(np.sum(m.dof_damping * qdot * qdot))


def read_lag_steps(env) -> float:
    """Measured staleness of what the env's controller reads, in physics steps: after a step,
    ``(q_read - q_now) / (q_dot T)`` of the fastest motor, with ``q_now`` from a fresh
    ``mj_forward`` on a copy of the state (1.0 in this env)."""
    u = env.unwrapped
    ph = u.physics
    q_read = ph.actuator_angles()
    d2 = mujoco.MjData(u.model)
    d2.qpos[:], d2.qvel[:], d2.act[:] = u.data.qpos, u.data.qvel, u.data.act
    mujoco.mj_forward(u.model, d2)
    q_now, qd_now = d2.actuator_length[ph.actuator_ids], d2.actuator_velocity[ph.actuator_ids]
    i = int(np.argmax(np.abs(qd_now)))
    return float((q_now[i] - q_read[i]) / (qd_now[i] * u.model.opt.timestep))


def kmax_theory(b_ns_per_m: float, b_virtual_ns_per_m: float, delay_s: float) -> float:
    """Low-frequency boundary ``(b + B) / d`` (N/m) of the module docstring."""
    return (b_ns_per_m + b_virtual_ns_per_m) / delay_s


__all__ = ["kmax_theory", "physical_damping_ns_per_m", "read_lag_steps"]
