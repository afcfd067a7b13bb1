"""Calibrate a MEPaM from its own camera: the calibrated model the encoder path then uses.

:func:`calibrate` fits each leg (:func:`.solver.fit_leg`) and returns a :class:`Calibration`:
the calibrated :class:`~mepam_env.geometry.DeviceGeometry` (identified alpha_i, tilt_i, w_x_i,
w_z_i, d1_i, d2_i; the nominal r_i, link length, radius, platform and belt ratios) plus the encoder
correction (identified zero offsets and per-motor belt ratios) that turns raw readings into the
motor angles of that geometry. ``Calibration.forward(readings)`` is encoder + FK with the
calibrated model; ``Calibration.motor_angles`` feeds any consumer of motor angles (the controller's
Jacobian, ``kinematics.forward_kinematics`` with ``calibration.geometry``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry import DeviceGeometry
from ..kinematics import forward_kinematics
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from .leg_model import PARAM_NAMES, leg_vector
from .observations import CalibrationData
from .solver import LegFit, fit_leg


@dataclass(frozen=True, eq=False)
class Calibration:
    """A calibrated model (module docstring).

    Attributes:
        geometry: the calibrated DeviceGeometry.
        encoder_offsets_rad: (6,) identified encoder zeros (reading = k theta + offset).
        belt_ratios: (6,) identified ratio of each motor (motor angle / driven angle).
        legs: the three :class:`~.solver.LegFit` (standard errors, rank, condition).
        n_poses: calibration poses used.
    """

    geometry: DeviceGeometry
    encoder_offsets_rad: np.ndarray
    belt_ratios: np.ndarray
    legs: tuple[LegFit, LegFit, LegFit]
    n_poses: int

    @property
    def ok(self) -> bool:
        """Every free parameter of every leg identified (else the result is flagged not identifiable
        and the undetermined parameters are the nominal ones)."""
        return all(f.ok for f in self.legs)

    @property
    def identifiable(self) -> bool:
        return self.ok

    def motor_angles(self, readings_rad) -> np.ndarray:
        """Readings (..., 6) -> motor angles of :attr:`geometry` (its belt ratios):
        ``k_geometry (reading - offset) / k_identified``."""
        g = self.geometry
        k_nom = np.array([g.belt_ratio_a, g.belt_ratio_b] * 3)
        return k_nom * (np.asarray(readings_rad, dtype=np.float64) - self.encoder_offsets_rad) / self.belt_ratios

    def forward(self, readings_rad, near: Pose | None = None) -> Pose:
        """Encoder + FK with the calibrated model (``kinematics.forward_kinematics``; raises its
        KinematicsError when no assembly mode exists)."""
        return forward_kinematics(self.motor_angles(readings_rad), self.geometry, near=near)

    def parameter_table(self) -> list[tuple[int, str, float, float, bool]]:
        """(leg, name, value, standard error, identifiable) for every parameter."""
        return [(i + 1, *row) for i, f in enumerate(self.legs) for row in f.table()]


def calibrate(data: CalibrationData, params: MEPaMParams | None = None,
              start: DeviceGeometry | None = None) -> Calibration:
    """Identify the leg chain from ``data`` (leg by leg), starting from ``start`` (default the nominal
    geometry of ``params``), zero offsets and the nominal belt ratios."""
    if not isinstance(data, CalibrationData):
        raise ValueError(f"data must be a CalibrationData, got {type(data).__name__}")
    p = params or DEFAULT_PARAMS
    nom = start or DeviceGeometry.from_params(p)
    fits, legs, offsets, ratios = [], [], np.zeros(6), np.ones(6)
    for i, leg in enumerate(nom.legs):
        p0 = leg_vector(leg, (0.0, 0.0), (nom.belt_ratio_a, nom.belt_ratio_b))
        fit = fit_leg(p0, data.readings_rad[:, 2 * i:2 * i + 2], data.axis_points_m[:, i], data.axis_directions[:, i])
        fits.append(fit)
        v = dict(zip(PARAM_NAMES, fit.params))
        legs.append(replace(leg, alpha_rad=v["alpha_rad"], tilt_rad=v["tilt_rad"], pivot_x_m=v["pivot_x_m"],
                            pivot_z_m=v["pivot_z_m"], arm_a_length_m=v["arm_a_length_m"],
                            arm_b_length_m=v["arm_b_length_m"]))
        offsets[2 * i:2 * i + 2] = (v["offset_a_rad"], v["offset_b_rad"])
        ratios[2 * i:2 * i + 2] = (v["ratio_a"], v["ratio_b"])
    offsets.setflags(write=False)
    ratios.setflags(write=False)
    return Calibration(nom.with_legs(legs), offsets, ratios, tuple(fits), data.n_poses)
