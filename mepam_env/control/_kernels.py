"""Compiled control step of the haptic loop: the commanded wrench and ``tau = J^T F + tau_g`` in one call.

:func:`mix_command` is the one implementation of the action modes (residual / wrench / torque);
:func:`control_step` runs the controller's two halves (``kinematics._kernels.haptic_jacobian``,
``haptic_torques``) around the packed virtual environment at X_hat
(``haptics._kernels.venv_wrench``) and :func:`mix_command`, in the order of the Python path
(``HapticController.begin``, ``VirtualEnv.wrench``, ``mix_command``, ``HapticController.torques``),
so its results are the same bits (``tests/test_step_equivalence.py``).
"""

from __future__ import annotations

from numba import njit

from ..haptics._kernels import venv_wrench
from ..kinematics import _kernels as KK

RESIDUAL, WRENCH, TORQUE = 0, 1, 2
"""Action-mode codes (``env.arguments.ACTION_MODES`` order)."""


@njit(cache=True)
def mix_command(wd, action, scale, mode, free_gain, wc_out, scaled_out):
    """``scaled_out`` = action * scale and ``wc_out`` the commanded wrench from F_d = ``wd``: residual
    mode F_d + scaled, with scaled multiplied by ``free_gain`` where F_d is exactly zero (free motion:
    1 = no gate, 0 = the contact gate, in between a free-motion residual at that fraction of the
    scale), wrench mode the scaled action; torque mode leaves ``wc_out`` (the scaled action is the
    extra torque)."""
    for k in range(6):
        scaled_out[k] = action[k] * scale[k]
    if mode == RESIDUAL:
        if free_gain != 1.0:
            free = True
            for k in range(6):
                if wd[k] != 0.0:
                    free = False
            if free:
                if free_gain == 0.0:
                    scaled_out[:] = 0.0
                else:
                    for k in range(6):
                        scaled_out[k] *= free_gain
        for k in range(6):
            wc_out[k] = wd[k] + scaled_out[k]
    elif mode == WRENCH:
        for k in range(6):
            wc_out[k] = scaled_out[k]


@njit(cache=True)
def control_step(q, qd, b_hat, rot_hat, g, j, twist, centroid, kinds, prm, composite, action, scale, mode,
                 free_gain,
                 wd_out, wc_out, scaled_out, gravity, grav_coef, grav_inv_k, zero6, limit, tau_raw, tau_out,
                 saturated, status_out):
    """One control step without the passivity controller, for a compiled virtual environment:
    J(q, X_hat), the estimated twist and centroid (``haptic_jacobian``), F_d = Z_env(X_hat) into
    ``wd_out``, the commanded wrench (:func:`mix_command`) and the clipped torques
    (``haptic_torques``: ``J^T wc + tau_g`` in residual / wrench mode, the scaled action without
    gravity in torque mode). ``status_out[0]`` = the Jacobian's status; returns the number of
    saturated motors."""
    status = KK.haptic_jacobian(q, qd, b_hat, g, j, twist, centroid)
    status_out[0] = status
    venv_wrench(kinds, prm, composite, centroid, twist[:3], rot_hat, True, twist[3:], wd_out)
    mix_command(wd_out, action, scale, mode, free_gain, wc_out, scaled_out)
    if mode == TORQUE:
        return KK.haptic_torques(j, b_hat, zero6, False, scaled_out, zero6, zero6, q, limit, tau_raw, tau_out,
                                 saturated)
    if gravity:
        return KK.haptic_torques(j, b_hat, wc_out, status == KK.OK, zero6, grav_coef, grav_inv_k, q, limit, tau_raw,
                                 tau_out, saturated)
    return KK.haptic_torques(j, b_hat, wc_out, status == KK.OK, zero6, zero6, zero6, q, limit, tau_raw, tau_out,
                             saturated)
