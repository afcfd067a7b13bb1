"""Encoder + FK with a calibrated model, compiled, for the pose sources that read the encoders.

The env's ``calibration=`` (and ``control.make_pose_source(..., encoder_fk=...)``) hands a
:class:`CalibratedEncoderFK` to the sources that compute a pose from the encoders:
``encoder`` (every step), ``vision_fused`` (the filter's encoder measurement and the gate of its
vision frames), ``vision_complementary`` and ``vision_image_complementary`` (the encoder track whose
bias vision removes). Each call applies the encoder correction of the :class:`~.calibrate.Calibration`
(``motor = k_geometry (reading - offset) / k_identified``) and solves the forward kinematics of the
calibrated :class:`~mepam_env.geometry.DeviceGeometry` (``kinematics._device_kernels.forward_newton``:
Newton on the three loop closures from the nominal closed-form seed, the mode nearest the held
estimate), which is what ``Calibration.forward`` computes, in the sources' buffers.

Not calibrated: the controller's Jacobian ``J(q, X_hat)`` and the gravity model keep the nominal
geometry. The leg-chain errors change J by a few 1e-3 relative, so the rendered wrench is off by a
few 1e-3 of itself (0.01 N of a 3 N push). The pose error they cause costs ``K * 0.36 mm`` on a
wall of stiffness K (0.7 N at 2,000 N/m), and that is what the calibration removes (docs/device_errors.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import DeviceGeometry
from ..kinematics import _device_kernels as DK
from ..kinematics.device import seed_vector
from ..params import MEPaMParams
from .calibrate import Calibration

ENCODER_SOURCES = ("encoder", "vision_fused", "vision_complementary", "vision_image_complementary")
"""Pose sources that compute a pose from the encoders, the ones ``calibration=`` applies to."""
FIXED_TOL = 1e-12
"""Largest difference (m, rad) between the calibration's fixed parts and the env's nominal geometry."""
LIMITS = {"length_m": 5e-3, "angle_rad": 0.05, "offset_rad": 0.1, "ratio_rel": 0.05}
"""Largest plausible identified difference from nominal: lengths (pivot, arms), angles (alpha, tilt),
encoder offsets, belt ratios (relative). A calibration beyond them is of another device geometry."""


def check_calibration(calibration, params: MEPaMParams) -> Calibration:
    """``calibration`` itself if it is a usable :class:`Calibration` of a device of nominal ``params``,
    else ValueError: not a Calibration, flagged not identifiable, or of another device geometry (its
    fixed parts, which are the nominal values it was calibrated from, differ from ``params``', or an
    identified value is beyond :data:`LIMITS` from nominal)."""
    if not isinstance(calibration, Calibration):
        raise ValueError("calibration must be None or a mepam_env.calibration.Calibration (from calibrate()), "
                         f"got {type(calibration).__name__}")
    if not calibration.ok:
        raise ValueError("calibration is flagged not identifiable (Calibration.ok is False: too few or "
                         "degenerate poses); calibrate again from more poses")
    nom, g = DeviceGeometry.from_params(params), calibration.geometry
    fixed = [("platform_vertices_m", float(np.abs(g.platform_vertices - nom.platform_vertices).max())),
             ("belt_ratio", max(abs(g.belt_ratio_a - nom.belt_ratio_a), abs(g.belt_ratio_b - nom.belt_ratio_b)))]
    for i, (lc, ln) in enumerate(zip(g.legs, nom.legs)):
        for name in ("base_radius_m", "link_length_m", "leg_radius_m"):
            fixed.append((f"leg {i + 1} {name}", abs(getattr(lc, name) - getattr(ln, name))))
    for name, diff in fixed:
        if not diff <= FIXED_TOL:
            raise ValueError(f"calibration is of another device geometry: its {name} differs from the env's params "
                             f"by {diff:.3g} (must be the nominal value, within {FIXED_TOL:g}); calibrate with "
                             "calibrate(data, params) for these params")
    if g.elbow_signs != nom.elbow_signs:
        raise ValueError(f"calibration is of another device geometry: elbow_signs {g.elbow_signs} != {nom.elbow_signs}")
    checks = []
    for i, (lc, ln) in enumerate(zip(g.legs, nom.legs)):
        for name in ("pivot_x_m", "pivot_z_m", "arm_a_length_m", "arm_b_length_m"):
            checks.append((f"leg {i + 1} {name}", abs(getattr(lc, name) - getattr(ln, name)), LIMITS["length_m"]))
        for name in ("alpha_rad", "tilt_rad"):
            d = abs(math.remainder(getattr(lc, name) - getattr(ln, name), 2.0 * math.pi))
            checks.append((f"leg {i + 1} {name}", d, LIMITS["angle_rad"]))
    k_nom = np.array([nom.belt_ratio_a, nom.belt_ratio_b] * 3)
    checks.append(("encoder_offsets_rad", float(np.abs(calibration.encoder_offsets_rad).max()), LIMITS["offset_rad"]))
    checks.append(("belt_ratios (relative)", float(np.abs(calibration.belt_ratios / k_nom - 1.0).max()),
                   LIMITS["ratio_rel"]))
    for name, diff, lim in checks:
        if not diff <= lim:
            raise ValueError(f"calibration is of another device geometry: its {name} is {diff:.3g} from the env's "
                             f"nominal value (valid: within {lim:g})")
    return calibration


class CalibratedEncoderFK:
    """Compiled encoder + FK of a calibration (module docstring).

    Args:
        calibration: a :class:`Calibration` (checked by :func:`check_calibration` against ``params``).
        params: the nominal parameters of the env / sources.

    Attributes: ``calibration``, ``geometry`` (the calibrated DeviceGeometry), ``motor_angles_rad``
    (6,), the corrected angles of the latest call, ``lengths_m`` (3,), its sliding lengths.
    """

    def __init__(self, calibration: Calibration, params: MEPaMParams) -> None:
        self.calibration = check_calibration(calibration, params)
        self.geometry = calibration.geometry
        g = self.geometry
        self._dg = g.packed()
        self._seed = seed_vector(g)
        self._offset = np.array(calibration.encoder_offsets_rad, dtype=np.float64)
        self._scale = np.array([g.belt_ratio_a, g.belt_ratio_b] * 3) / np.asarray(calibration.belt_ratios)
        self.motor_angles_rad = np.zeros(6)
        self.lengths_m = np.zeros(3)

    def forward_near(self, q, near_b: np.ndarray, b_out: np.ndarray, rot_out: np.ndarray) -> bool:
        """Readings ``q`` (6,) -> the calibrated pose nearest the vertices ``near_b`` (3, 3) into ``b_out``
        (3, 3) B_i and ``rot_out`` (3, 3); False (outputs zero) for non-finite readings, no assembly mode
        or no convergence (the same contract as ``kinematics._kernels.forward_near``)."""
        m = self.motor_angles_rad
        np.subtract(q, self._offset, out=m)
        m *= self._scale
        if not np.isfinite(m).all():
            b_out[:] = 0.0
            rot_out[:] = 0.0
            return False
        return DK.forward_newton(m, self._dg, self._seed, np.ascontiguousarray(near_b), True, b_out, rot_out,
                                 self.lengths_m) == DK.OK


def calibrated_encoder_fk(calibration, params: MEPaMParams, pose_source: str) -> CalibratedEncoderFK | None:
    """The env's ``calibration`` argument: None -> None (nominal encoder FK); else a
    :class:`CalibratedEncoderFK`, ValueError if ``pose_source`` reads no encoders (:data:`ENCODER_SOURCES`)
    or the calibration is not usable (:func:`check_calibration`)."""
    if calibration is None:
        return None
    fk = CalibratedEncoderFK(calibration, params)
    if pose_source not in ENCODER_SOURCES:
        raise ValueError(f"calibration applies to the pose sources that read the encoders {ENCODER_SOURCES}; "
                         f"pose_source={pose_source!r} does not (use calibration=None)")
    return fk
