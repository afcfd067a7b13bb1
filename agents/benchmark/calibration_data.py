"""Static poses of a true device for the ``calibration`` mode: encoder readings, edge lines, truth.

Two ways, chosen by the device: without load-dependent errors (belt, backlash, clearances) the
static pose is kinematic (true IK -> encoders; analytic true lines), exact and fast; with them,
the device is put at the pose in MuJoCo and held there for :data:`SETTLE_STEPS` steps by its
static (gravity) torques plus a stiff joint PD, so the belts carry the holding torques and the
pins sit where the loads put them; then the encoders read the motor side, the true pose is the
simulated platform's and the lines are those of the simulated link bodies. Images (``"image"``:
rendered at 2048 x 1536 by the true device's camera, extracted with free lines, ``IMAGE_SETTINGS``)
always come from the simulation.
"""

from __future__ import annotations

import numpy as np

from mepam_env.device import Encoders, TrueDevice, edge_lines_of_axes, true_edge_lines
from mepam_env.kinematics import KinematicsError, inverse_kinematics
from mepam_env.pose import Pose

SETTLE_STEPS = 80
"""Steps held at each pose (> the play's 50-step settle ramp)."""
IMAGE_SIZE = (2048, 1536)


def image_settings():
    """Extraction with free lines: the default constrains each edge through the NOMINAL vanishing
    point, which a true device's leg directions miss (0.05 deg: ~1 px over the edge, fit rejected)."""
    from mepam_env.vision.extraction import ExtractionSettings
    return ExtractionSettings(known_direction=False)


class DevicePoses:
    """Observations of one true device at given poses (module docstring)."""

    def __init__(self, device: TrueDevice, need_sim: bool) -> None:
        self.device = device
        self.sim = None
        if need_sim or device.has_load_errors:
            from mepam_env.sim import MEPaMSim
            self.sim = MEPaMSim(device=device)
            self.encoders = Encoders(device, self.sim)
        else:
            self.encoders = Encoders(device)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()

    def observe(self, pose: Pose, sources: tuple[str, ...], rng: np.random.Generator):
        """(readings (6,), true Pose, {source: lines (3, 2, 3) or None}) at ``pose``, or None if the
        true device cannot reach it. Sources: ``"none"``, ``"paper"``, ``"gauss0.3"``, ``"image"``."""
        dev = self.device
        try:
            q = inverse_kinematics(pose, dev.geometry)
        except KinematicsError:
            return None
        lines = {}
        if self.sim is None:
            readings = self.encoders.read(q).copy()
            truth = pose
            for s in sources:
                lines[s] = true_edge_lines(dev, pose, _noise(s), rng)
            return readings, truth, lines
        sim = self.sim
        q0 = sim.set_pose(pose)
        tau = sim.static_torques()
        for _ in range(SETTLE_STEPS):
            sim.step(tau + sim.pd_torques(q0, np.zeros(6), 50.0, 0.5))
        readings = self.encoders.read(sim.actuator_angles()).copy()
        truth = sim.platform_pose()
        m, d = sim.model, sim.data
        links = [m.body(f"leg{i}_link").id for i in (1, 2, 3)]
        a = d.xpos[links].copy()
        y = d.xmat[links].reshape(3, 3, 3)[:, :, 1].copy()
        for s in sources:
            if s == "image":
                from mepam_env.vision.extraction import extract_leg_lines
                img = sim.render_camera(*IMAGE_SIZE)
                ext = extract_leg_lines(img, dev.nominal_camera.scaled(*IMAGE_SIZE), dev.nominal,
                                        settings=image_settings())
                lines[s] = ext.lines if ext.ok else None
            else:
                lines[s] = edge_lines_of_axes(dev, a, y, _noise(s), rng)
        return readings, truth, lines


def _noise(source: str):
    return {"none": "none", "paper": "paper", "gauss0.3": ("gaussian", 0.3)}[source]
