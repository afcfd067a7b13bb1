"""The real device is not the nominal model (DESIGN.md section 7): error classes and presets
(:class:`DeviceErrors`), one drawn device (:class:`TrueDevice`), its encoders, and the
edge lines its true legs show its true camera. The controller and the estimators keep using
the nominal ``MEPaMParams``; only the simulation sees the true device."""

from .encoders import Encoders
from .errors import ERROR_CLASSES, PRESETS, DeviceErrors, TrueDevice, as_device_errors
from .lines import TrueLineModel, edge_lines_of_axes, true_edge_lines

__all__ = ["ERROR_CLASSES", "PRESETS", "DeviceErrors", "Encoders", "TrueDevice", "TrueLineModel",
           "as_device_errors", "edge_lines_of_axes", "true_edge_lines"]
