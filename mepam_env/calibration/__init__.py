"""Calibration of the leg chain from leg observation (DESIGN.md section 7, beyond the paper).

Each leg's encoder angles and its observed axis are related only by that leg's parameters, so
each leg is identified alone (:mod:`.solver`) from N static poses (:mod:`.observations`) through
the model of :mod:`.leg_model`; :func:`calibrate` returns the calibrated model
(:class:`Calibration`: a DeviceGeometry plus the encoder correction, with per-parameter standard
errors, rank and condition of each leg's identification Jacobian), which the encoder pose sources
use through :class:`CalibratedEncoderFK` (the env's ``calibration=``). Identified per leg: alpha_i,
the pivot-axis tilt, w_x_i, w_z_i, d1_i, d2_i, both encoder offsets and both belt ratios (10);
fixed at nominal: r_i (not observable: it moves A_i along the link axis, and the sliding length
absorbs it), the link length and radius and the platform (not in the leg chain).
"""

from .calibrate import Calibration, calibrate
from .encoder_model import ENCODER_SOURCES, CalibratedEncoderFK, calibrated_encoder_fk, check_calibration
from .leg_model import FIXED, PARAM_NAMES
from .observations import CalibrationData, axes_from_lines
from .solver import LegFit, fit_leg

__all__ = ["ENCODER_SOURCES", "FIXED", "PARAM_NAMES", "CalibratedEncoderFK", "Calibration", "CalibrationData", "LegFit",
           "axes_from_lines", "calibrate", "calibrated_encoder_fk", "check_calibration", "fit_leg"]
