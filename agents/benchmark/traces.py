"""Haptic-loop traces shared by the ``wall`` and ``controllers`` modes.

:func:`agents.metrics.run_episode` records the per-step ``info`` arrays (felt,
ideal and desired wrenches, estimation errors, torques, actions); the contact and
energy metrics also need the *true* avatar motion, which :class:`PoseRecorder`
(passed as its ``frame_fn``) reads from the simulator after the reset and after
every step.

Energy at the user port (DESIGN.md section 8; the passivity measure)
--------------------------------------------------------------------
The env integrates the energy the device absorbs from the hand, ``E(t)``, from the
grip wrench and the true handle motion (``info["energy_user_port_j"]``,
:mod:`mepam_env.env.port_energy`); :class:`PoseRecorder` keeps it per step and
:func:`user_port_created_j` gives the energy created, ``max(0, -min_t E)``. It
needs no estimated quantity and counts everything the loop does.

Energy balance of the commanded wrench (the controller-side view)
-----------------------------------------------------------------
The controller holds the commanded haptic wrench ``W_k = (F_k, M_k)`` (force at
the centroid, moment, F0; what the env reports as ``info["wrench_commanded"]``:
``F_d`` plus the agent's residual after the residual gate in ``residual`` mode,
the agent's wrench in ``wrench`` mode; gravity compensation excluded) over the
control period ``k``. The work it does on the real device over that
period is, exactly for a zero-order hold, ``F_k . (c_{k+1} - c_k)`` plus
``M_k . theta_k`` (``theta_k`` the rotation vector of ``R_{k+1} R_k^T``, first
order), with ``c``, ``R`` the *true* centroid and orientation. The energy
balance is

    G(t_k) = sum_{j<k} [F_j . dc_j + M_j . theta_j] + U(c_k, R_k) - U(c_0, R_0)

where ``U`` is the virtual environment's potential (``potential_j``) at the true
pose. For an ideal (continuous, exactly known pose) passive environment
``G(t) = -(energy dissipated by its damper) <= 0`` at all times; a positive
``G`` is energy the sampled, estimated rendering created (ZOH of the spring,
estimation noise and delay, residuals). The reported passivity violation is
``max(0, max_t G(t))`` (J). Torque clipping is ignored (the commanded, not the
delivered, wrench), so saturation makes the proxy conservative only when the
clipped torque would have done positive work.
"""

from __future__ import annotations

import numpy as np


class PoseRecorder:
    """``frame_fn`` for :func:`agents.metrics.run_episode`: true centroid and rotation per step.

    After an episode: ``centroids`` (T+1, 3) and ``rotations`` (T+1, 3, 3) (index 0 is the reset
    state), ``wrenches_commanded`` (T, 6) (the env's ``info["wrench_commanded"]`` of each step),
    ``energy_user_port_j`` (T+1,) (the env's ``info["energy_user_port_j"]``, 0 at the reset),
    ``venv`` (the episode's virtual environment), ``action_scale`` (6,) and ``action_mode``.
    """

    def __init__(self) -> None:
        self._c: list = []
        self._r: list = []
        self._w: list = []
        self._e: list = []
        self.venv = None
        self.action_scale = np.zeros(6)
        self.action_mode = "residual"

    def __call__(self, env, t: int) -> None:
        u = env.unwrapped
        if t == 0:
            self._c, self._r, self._w, self._e = [], [], [], []
            self.venv = u.scenario.venv
            self.action_scale = u.action_scale  # (a copy)
            self.action_mode = u.action_mode
        pose = u.physics.true_pose()
        self._c.append(pose.centroid(u.params))
        self._r.append(pose.rotation)
        self._e.append(u.user_port.energy_j)
        if t > 0:
            self._w.append(u.wrench_commanded)

    @property
    def centroids(self) -> np.ndarray:
        return np.asarray(self._c, float).reshape(-1, 3)

    @property
    def rotations(self) -> np.ndarray:
        return np.asarray(self._r, float).reshape(-1, 3, 3)

    @property
    def wrenches_commanded(self) -> np.ndarray:
        return np.asarray(self._w, float).reshape(-1, 6)

    @property
    def energy_user_port_j(self) -> np.ndarray:
        return np.asarray(self._e, float)

    def commanded_wrench(self) -> np.ndarray:
        """(T, 6) :func:`commanded_wrench` of the recorded episode."""
        return commanded_wrench(self.wrenches_commanded, self.action_mode)

    def penetration_m(self) -> np.ndarray:
        """(T,) contact depth of the true centroid after each step (0 for environments without surfaces)."""
        return np.array([self.venv.penetration_m(c) for c in self.centroids[1:]])


def commanded_wrench(wrench_commanded: np.ndarray, action_mode: str) -> np.ndarray:
    """(T, 6) haptic wrench the controller rendered through J^T: the env's own
    ``info["wrench_commanded"]`` per step (after action clipping and the residual gate, before
    motor-torque clipping); NaN in torque mode (no wrench is commanded there)."""
    w = np.asarray(wrench_commanded, float).reshape(-1, 6)
    if action_mode == "torque":
        return np.full_like(w, np.nan)
    return w.copy()


def user_port_created_j(energy_j: np.ndarray) -> float:
    """Energy created at the user port, ``max(0, -min_t E(t))`` (J) of a recorded ``E`` (from rest)."""
    e = np.asarray(energy_j, float)
    if not len(e) or not np.isfinite(e).all():
        return float("nan")
    return float(max(0.0, -np.min(e)))


def _rotvec_small(r_rel: np.ndarray) -> np.ndarray:
    """(T, 3) rotation vectors of (T, 3, 3) relative rotations (first order: the skew part)."""
    return 0.5 * np.stack([r_rel[:, 2, 1] - r_rel[:, 1, 2], r_rel[:, 0, 2] - r_rel[:, 2, 0],
                           r_rel[:, 1, 0] - r_rel[:, 0, 1]], axis=1)


def energy_balance(centroids: np.ndarray, rotations: np.ndarray, wrench: np.ndarray, venv) -> np.ndarray:
    """G(t_k) (J), shape (T+1,), of the module docstring; ``wrench`` (T, 6) held over each period."""
    c = np.asarray(centroids, float)
    r = np.asarray(rotations, float)
    w = np.asarray(wrench, float)
    dc = np.diff(c, axis=0)
    theta = _rotvec_small(np.einsum("tij,tkj->tik", r[1:], r[:-1]))
    work = np.einsum("ti,ti->t", w[:, :3], dc) + np.einsum("ti,ti->t", w[:, 3:], theta)
    u = np.array([venv.potential_j(ci, ri) for ci, ri in zip(c, r)])
    return np.concatenate([[0.0], np.cumsum(work)]) + (u - u[0])


def energy_created_j(balance: np.ndarray) -> float:
    """Passivity violation: ``max(0, max_t G(t))`` (J); NaN when G is undefined (torque mode)."""
    if not len(balance) or not np.isfinite(balance).all():
        return float("nan")
    return float(max(0.0, np.max(balance)))


def step_response(t_s: np.ndarray, y: np.ndarray, settle_window_s: float = 0.5, band: float = 0.02) -> dict:
    """Overshoot and settling of a contact response ``y(t)`` (e.g. penetration) that starts at 0.

    * onset: first sample with ``y > 0`` (contact); NaN everywhere without contact;
    * final: mean of ``y`` over the last ``settle_window_s``;
    * overshoot_pct: ``100 (max y - final) / final`` (>= 0);
    * settling_time_s: from the onset to the end of the last sample outside ``final (1 +- band)``;
      NaN (not settled) when that sample lies inside the final window.
    """
    t = np.asarray(t_s, float)
    y = np.asarray(y, float)
    nan = float("nan")
    out = {"onset_s": nan, "final": nan, "peak": nan, "overshoot_pct": nan, "settling_time_s": nan}
    contact = np.nonzero(y > 0.0)[0]
    if len(t) < 2 or not len(contact):
        return out
    dt = float(t[1] - t[0])
    win = t >= t[-1] - settle_window_s + 1e-12
    final = float(y[win].mean())
    i0 = int(contact[0])
    out.update(onset_s=float(t[i0]), final=final, peak=float(y[i0:].max()))
    if final <= 0.0:
        return out
    out["overshoot_pct"] = max(0.0, 100.0 * (out["peak"] - final) / final)
    outside = np.nonzero(np.abs(y[i0:] - final) > band * abs(final))[0]
    last = i0 + int(outside[-1]) if len(outside) else i0
    if not win[last] or not len(outside):
        out["settling_time_s"] = float(t[last] + dt - t[i0]) if len(outside) else 0.0
    return out


def window_mean(t_s: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of ``x`` (T, ...) over the last ``window_s`` of ``t_s``."""
    t = np.asarray(t_s, float)
    return np.asarray(x, float)[t >= t[-1] - window_s + 1e-12].mean(axis=0)


