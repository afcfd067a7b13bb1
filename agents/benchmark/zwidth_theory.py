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

Camera paths (:func:`estimate_response`, :func:`kmax_band`). A camera frame captured at ``t_c`` (of
the same one-step-old truth) is used from ``t_c + L`` to ``t_c + L + T_c`` (latency ``L``, frame period
``T_c``): at the control steps of one frame period it is ``tau_k = L + k T`` old, ``k = 0..T_c/T - 1``.
The estimate is a periodically time-varying function of the motion; the power it exchanges with a
motion at ``w`` is set by its baseband component, the mean over the frame period of the per-step
transfers, ``H_0(w) = mean_k e^{-j w (T + tau_k)} [H_p(w) + tau_k H_v(w)]`` (the other harmonics move
the device at other frequencies). Held frames: ``H_p = 1, H_v = 0`` (low-frequency delay
``T + L + (T_c - T) / 2``). Predicted (``control/predicted.py``): ``H_p, H_v`` of the alpha-beta tracker
at the frame rate, extrapolated by ``tau_k + lead``. The rendered wall is passive at ``w`` when
``b + Re[K H_0(w) / (j w)] + B cos(w T) >= 0``; :func:`kmax_band` takes the largest K for which this
holds for every ``w`` up to the contact mode ``sqrt(K / m)`` (the band a tap or a push excites; at
``w -> 0`` it is ``(b + B) / d`` again).
"""

from __future__ import annotations

import math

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


def alpha_beta_response(w_rad_s, alpha: float, beta: float, period_s: float):
    """Frequency responses ``(H_p, H_v)`` (position, velocity per unit position) of the alpha-beta
    tracker of ``control/predicted.py`` (predict ``p + v h``, correct with ``alpha e`` and ``beta e / h``)
    sampling ``e^{j w t}`` every ``period_s``, at the frame instants."""
    w = np.atleast_1d(np.asarray(w_rad_s, float))
    h = period_s
    m = (np.eye(2) - np.outer([alpha, beta / h], [1.0, 0.0])) @ np.array([[1.0, h], [0.0, 1.0]])
    z = np.exp(1j * w * h)
    # s = (z I - M)^{-1} z g, 2x2 inverse written out
    a, b, c, d = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
    g0, g1 = alpha * z, beta / h * z
    det = (z - a) * (z - d) - b * c
    return ((z - d) * g0 + b * g1) / det, (c * g0 + (z - a) * g1) / det


def estimate_response(w_rad_s, path: str, control_dt_s: float = 1e-3, camera_period_s: float = 4e-3,
                      latency_s: float = 4e-3, gains: tuple[float, float] = (1.0, 1.0), lead_s: float = 0.0,
                      read_lag_s: float | None = None):
    """Baseband response ``H_0(w)`` of the pose estimate the wall uses to the true motion (module
    docstring): ``path`` "sample" (oracle, encoder: one step old), "held" (camera frames held) or
    "predicted" (alpha-beta ``gains`` on the frames, extrapolated by ``tau_k + lead_s``). ``read_lag_s``:
    the staleness of the truth every source sees (default one control period)."""
    w = np.atleast_1d(np.asarray(w_rad_s, float))
    lag = np.exp(-1j * w * (control_dt_s if read_lag_s is None else read_lag_s))
    if path == "sample":
        return lag
    taus = latency_s + control_dt_s * np.arange(int(round(camera_period_s / control_dt_s)))
    delay = np.exp(-1j * np.outer(w, taus)) * lag[:, None]
    if path == "held":
        return delay.mean(axis=1)
    if path != "predicted":
        raise ValueError(f"path must be 'sample', 'held' or 'predicted', got {path!r}")
    hp, hv = alpha_beta_response(w, gains[0], gains[1], camera_period_s)
    return (delay * (hp[:, None] + (taus[None, :] + lead_s) * hv[:, None])).mean(axis=1)


def kmax_band(b_ns_per_m: float, b_virtual_ns_per_m: float, mass_kg: float, path: str, k_lo: float = 10.0,
              k_hi: float = 1e5, **kw) -> float:
    """Largest K (N/m) with ``b + Re[K H_0 / (j w)] + B cos(w T) >= 0`` for ``0 < w <= sqrt(K / m)``
    (module docstring); ``kw`` go to :func:`estimate_response`. Bisection in log K (the condition is
    monotone in K wherever ``Re[H_0 / j w] < 0``)."""
    dt = kw.get("control_dt_s", 1e-3)
    w = np.geomspace(1e-2, math.sqrt(k_hi / mass_kg), 4000)
    re = (estimate_response(w, path, **kw) / (1j * w)).real
    damp = b_ns_per_m + b_virtual_ns_per_m * np.cos(w * dt)

    def passive(k: float) -> bool:
        band = w <= math.sqrt(k / mass_kg)
        return bool(np.all(damp[band] + k * re[band] >= 0.0))

    if not passive(k_lo):
        return 0.0
    lo, hi = k_lo, k_hi
    for _ in range(50):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if passive(mid) else (lo, mid)
    return lo


def theory_table(b_ns_per_m: float = 0.216, b_virtual_ns_per_m: float = 2.0, masses_kg=(0.54, 0.94)) -> str:
    """Markdown table of :func:`kmax_band` for the env's estimate paths (250 Hz, 4 ms camera; the
    predictor's gains from ``PredictorParams`` defaults and each noise model's measurement std) and
    their ratio to the one-step-old encoder path, for each mass bounding the contact mode (the device
    alone, with the hand)."""
    from mepam_env.control.predicted import PredictorParams, alpha_beta_gains
    from mepam_env.control.sources import measurement_std

    p = PredictorParams()
    paths = [("encoder / oracle (one step old)", "sample", {}), ("held frames", "held", {})]
    for noise in ("none", ("gaussian", 0.3), "paper"):
        g = alpha_beta_gains(p.accel_std_m_s2, measurement_std(noise)[0], 4e-3)
        label = noise if isinstance(noise, str) else f"gauss {noise[1]:g}"
        paths.append((f"predicted, {label} gains (alpha {g[0]:.3f}, beta {g[1]:.3f})", "predicted", {"gains": g}))
    g0 = alpha_beta_gains(p.accel_std_m_s2, measurement_std("none")[0], 4e-3)
    paths.append(("predicted, none gains, lead 0.5 ms", "predicted", {"gains": g0, "lead_s": 0.5e-3}))
    paths.append(("predicted, none gains, lead 1 ms", "predicted", {"gains": g0, "lead_s": 1e-3}))
    head = "| path | " + " | ".join(f"K_max, m = {m:g} kg (N/m) | ratio" for m in masses_kg) + " |"
    rows = [head, "|---|" + "---:|---:|" * len(masses_kg)]
    ref = [kmax_band(b_ns_per_m, b_virtual_ns_per_m, m, "sample") for m in masses_kg]
    for label, path, kw in paths:
        ks = [kmax_band(b_ns_per_m, b_virtual_ns_per_m, m, path, **kw) for m in masses_kg]
        rows.append(f"| {label} | " + " | ".join(f"{k:,.0f} | {k / r:.2f}" for k, r in zip(ks, ref)) + " |")
    return "\n".join(rows)


__all__ = ["alpha_beta_response", "estimate_response", "kmax_band", "kmax_theory", "physical_damping_ns_per_m",
           "read_lag_steps", "theory_table"]
