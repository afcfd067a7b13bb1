"""Joint clearances of a true device in the simulation: play that follows the load (DESIGN.md 7).

A pin of radius r in a bore of radius r + c rests against the bore on the side the load pushes
it: the body that receives the joint force F from the other sits at ``-c F / |F|`` from the
coaxial position (gravity: an arm hanging on its pivot sags by c). Joint forces of the device
are large against the time scale of the play (a 10 um gap is crossed in well under a step), so
the play is quasi-static: after every physics step, :meth:`ClearancePlay.update` reads each
joint's force of that step from MuJoCo (``cfrc_int``, the force on a body from its parent,
equality forces included; computed by the step itself, so an ``mj_forward`` in between, e.g. by
``static_torques``, changes nothing) and moves the child's frame in its parent (``body_pos``)
by ``-c F / sqrt(|F|^2 + F_0^2)`` (``F_0`` = :data:`FORCE_SCALE_N` keeps the offset continuous
through zero load), within a friction cone and after a settle ramp (below). The bodies really move: the platform, the links and their
rendered images go where the play puts them, and the constraint solver closes the loops around
the offsets. Where:

* ``hinge_clearance_m`` (below A_i, leg chain): the arm-A pivot (``leg{i}_arm_a`` in the world)
  and the elbow (``leg{i}_arm_b`` in arm A), radial play only (the force's component along the
  hinge axis is removed). It moves A_i and the legs the camera sees; the encoders do not see it.
* ``joint_clearance_m`` (above A_i): the cylindrical joint and the universal joint at B_i, each
  with this clearance, in series: their play along the link axis y_i is taken up by the slide
  (l_i), so together they move the platform vertex off the leg's axis by up to ``2 c``, radially:
  the sleeve (``leg{i}_sleeve``) in the link, radial to y_i, by ``2 c``. Neither the encoders nor
  the legs see it. (Measured dead ends: moving the closure welds' sites makes the weld force feed
  back into the play's direction, loops of legs 2-3 open by 20-60 um; an offset of the universal
  joint's cross in the sleeve turns with the nearly free cylindrical hinge and rattles.)

Why not MuJoCo joints with limits: a radial play is a disc, two limited slides a square; it would
add 2 DOFs per hinge (12 + 9 more) with hard limits that chatter under reversing loads, and
change the nominal model's structure (``device_errors="none"`` must stay bit for bit). The
nominal device has no :class:`ClearancePlay` (``MEPaMSim.device_play`` is None) and no update.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import njit

FORCE_SCALE_N = 0.02
"""Load (N) below which the play offset shrinks linearly to zero (joint loads are 0.2-3 N here)."""

FILTER_TIME_S = 0.005
"""Time constant (s) of the first-order filter on the joint loads that set the play's direction."""

FRICTION = 0.2
"""Coulomb friction coefficient pin/bore (lubricated steel on steel, 0.1-0.2): the friction angle
``atan(0.2) = 11 deg`` the load must turn by before the pin slides along its bore."""

SETTLE_STEPS = 50
"""After a reset (pins centred by ``set_pose``) the play grows to its load position over this many
steps, slow enough for the loop welds to follow (a jump opens the loops by ~60 um for one step)."""

LEGS = (1, 2, 3)


class ClearancePlay:
    """Load-following play of the arm hinges and the platform joints (module docstring).

    Args:
        model, data: the compiled model (already holding the device, ``sim.device.apply_device``)
            and its data.
        hinge_clearance_m, joint_clearance_m: radial clearances (m), >= 0.
    Attributes:
        offsets_m: (9, 3) current offsets in the world frame: rows 0-5 the hinges (leg 1 pivot,
            leg 1 elbow, leg 2 ...), rows 6-8 the joints at B_i of legs 1-3.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, hinge_clearance_m: float,
                 joint_clearance_m: float, force_scale_n: float = FORCE_SCALE_N,
                 filter_time_s: float = FILTER_TIME_S, friction: float = FRICTION) -> None:
        self.model, self.data = model, data
        m = model
        force, frame, axis, clear = [], [], [], []
        self._body_ids = []
        for i in LEGS:
            for child, parent in ((f"leg{i}_arm_a", "world"), (f"leg{i}_arm_b", f"leg{i}_arm_a")):
                b = m.body(child).id
                self._body_ids.append(b)
                force.append(b)
                frame.append(m.body(parent).id)
                axis.append(int(m.body_jntadr[b]))
                clear.append(float(hinge_clearance_m))
        for i in LEGS:  # cylindrical + universal joint: one radial play of the sleeve on the link, 2 c
            b = m.body(f"leg{i}_sleeve").id
            self._body_ids.append(b)
            force.append(b)
            frame.append(m.body(f"leg{i}_link").id)
            axis.append(int(m.body_jntadr[b]))
            clear.append(2.0 * float(joint_clearance_m))
        self._force = np.array(force)
        self._frame = np.array(frame)
        self._axis = np.array([max(a, 0) for a in axis])
        self._radial_flag = np.array([a >= 0 for a in axis], dtype=np.bool_)
        self._clear = np.array(clear)
        self._f0_sq = float(force_scale_n) ** 2
        self._body_ids = np.array(self._body_ids)
        self.body_base = m.body_pos[self._body_ids].copy()
        self.offsets_m = np.zeros((len(force), 3))
        self._alpha = min(1.0, float(model.opt.timestep) / float(filter_time_s))
        self._load = np.zeros((len(force), 3))
        self._local = np.zeros((len(force), 3))
        self._cos_friction = float(np.cos(np.arctan(friction)))
        self._sin_friction = float(np.sin(np.arctan(friction)))
        self._fresh = True
        self._ramp, self._ramp_steps = 0, int(SETTLE_STEPS)

    def update(self) -> None:
        """Move the children to the play position of the last step's joint forces (after ``mj_step``)."""
        d = self.data
        ramp = 1.0
        if self._ramp < self._ramp_steps:  # after a reset the pins settle over a few steps
            self._ramp += 1
            ramp = self._ramp / self._ramp_steps
        _play_update(d.cfrc_int, d.xaxis, d.xmat, self.model.body_pos, self._force, self._axis, self._radial_flag,
                     self._frame, self._body_ids, self.body_base, self._clear, self._load, self._local, self.offsets_m,
                     self._alpha, self._fresh, self._f0_sq, self._cos_friction, self._sin_friction, ramp)
        self._fresh = False

    def get_state(self) -> dict:
        """Copies of everything :meth:`update` carries from step to step (for pickling the simulation):
        the offsets, the filtered loads, the pins' local positions, the settle ramp and the moved
        ``body_pos`` rows."""
        return {"offsets_m": self.offsets_m.copy(), "load": self._load.copy(), "local": self._local.copy(),
                "fresh": self._fresh, "ramp": self._ramp, "body_pos": self.model.body_pos[self._body_ids].copy()}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` snapshot (same device)."""
        self.offsets_m[:] = state["offsets_m"]
        self._load[:] = state["load"]
        self._local[:] = state["local"]
        self._fresh, self._ramp = bool(state["fresh"]), int(state["ramp"])
        self.model.body_pos[self._body_ids] = state["body_pos"]

    def clear(self) -> None:
        """Back to the coaxial positions (no offset); the next :meth:`update` restarts the load filter."""
        self.offsets_m[:] = 0.0
        self._local[:] = 0.0
        self._fresh = True
        self._ramp = 0
        self.model.body_pos[self._body_ids] = self.body_base


def clearance_play(model: mujoco.MjModel, data: mujoco.MjData, device) -> ClearancePlay | None:
    """The play of ``device`` (a TrueDevice) in ``model``, None for no device or no clearance."""
    if device is None or not (device.hinge_clearance_m > 0.0 or device.joint_clearance_m > 0.0):
        return None
    return ClearancePlay(model, data, device.hinge_clearance_m, device.joint_clearance_m)


@njit(cache=True)
def _play_update(cfrc_int, xaxis, xmat, body_pos, force_ids, axis_ids, radial, frame_ids, body_ids, body_base,
                 clear, load, local, offsets, alpha, fresh, f0_sq, cos_f, sin_f, ramp):  # pragma: no cover
    """:meth:`ClearancePlay.update`: filter the loads, turn the pin within its friction cone, write body_pos."""
    for n in range(force_ids.shape[0]):
        b = force_ids[n]
        f = np.empty(3)
        for k in range(3):
            if fresh:
                load[n, k] = cfrc_int[b, 3 + k]
            else:
                load[n, k] += alpha * (cfrc_int[b, 3 + k] - load[n, k])
            f[k] = load[n, k]
        if radial[n]:
            a = axis_ids[n]
            fa = f[0] * xaxis[a, 0] + f[1] * xaxis[a, 1] + f[2] * xaxis[a, 2]
            for k in range(3):
                f[k] -= fa * xaxis[a, k]
        fn = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        r = frame_ids[n]
        u = np.zeros(3)  # wanted direction -F / |F| in the parent's frame: -R^T f / |f|
        if fn > 0.0:
            for i in range(3):
                u[i] = -(xmat[r, i] * f[0] + xmat[r, 3 + i] * f[1] + xmat[r, 6 + i] * f[2]) / fn
        ln = math.sqrt(local[n, 0] ** 2 + local[n, 1] ** 2 + local[n, 2] ** 2)
        direction = u.copy()
        if not fresh and ln > 0.0:
            e = local[n] / ln
            c = e[0] * u[0] + e[1] * u[1] + e[2] * u[2]
            if c >= cos_f:  # within the friction cone: the pin stays
                direction[:] = e
            else:  # slides to the cone's edge, on the side it came from
                w = e - c * u
                wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
                if wn > 0.0:
                    direction[:] = cos_f * u + sin_f * w / wn
        mag = ramp * clear[n] * fn / math.sqrt(fn * fn + f0_sq)
        for k in range(3):
            local[n, k] = mag * direction[k]
        j = body_ids[n]
        for k in range(3):
            body_pos[j, k] = body_base[n, k] + local[n, k]
        for i in range(3):
            offsets[n, i] = xmat[r, 3 * i] * local[n, 0] + xmat[r, 3 * i + 1] * local[n, 1] + \
                xmat[r, 3 * i + 2] * local[n, 2]
