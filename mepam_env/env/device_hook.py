"""The env's ``device_errors`` / ``resample_device`` arguments: which true device is simulated.

:class:`DeviceModel` is constructed by the env and called at reset and at each encoder read:

* ``device_errors="none"`` (default): the nominal device, exactly today's behaviour (no
  draw from the env's RNG, encoder readings are the true angles, same objects);
* a preset name (``"typical"``, ``"worn"``) or a :class:`~mepam_env.device.DeviceErrors`:
  a new device per episode, drawn from a child of the env's RNG (``Generator.spawn``: the
  env's own stream is not advanced, so a seed gives the same scenario with and without device
  errors, and ``reset(seed=s)`` the same device), unless ``resample_device=False`` (one device,
  drawn at the first reset, kept);
* a :class:`~mepam_env.device.TrueDevice`: that device, every episode.

At reset the device goes into the simulation in place (``sim.device.apply_device``, ~5 ms;
no MjSpec rebuild), the vision sources observe the true legs through the true camera
(``device.TrueLineModel``), and :meth:`read` turns true motor angles into encoder readings
(true offsets, 14-bit quantisation). The controller, the gravity model and every estimator
keep the nominal ``params`` and camera; the estimators' integrity gate adds the model-error std
``device.gate_model.model_sigma_px`` of the DECLARED errors (the preset or DeviceErrors; for a
TrueDevice, or a ``reset(options={"device": ...})``, the ``errors`` it was drawn from; zero for
"none" and for a hand-built TrueDevice), the tracking gate ``sqrt(noise_m^2 +
model_vertex_noise_m^2)`` and the rendered-frame extraction its free-line refit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .. import validation as _v
from ..control.tracking_gate import TrackingGate
from ..device import DeviceErrors, Encoders, TrueDevice, TrueLineModel, as_device_errors
from ..device.gate_model import declared_errors, model_sigma_px, model_vertex_noise_m
from ..params import MEPaMParams
from ..sim.device import apply_device
from ..vision.camera import PinholeCamera
from ..vision.extraction import DEFAULT_SETTINGS


def check_device_arguments(device_errors, resample_device) -> None:
    """ValueError / TypeError for invalid ``device_errors`` / ``resample_device``."""
    as_device_errors(device_errors)
    _v.boolean("", "resample_device", resample_device)


class DeviceModel:
    """The true device of an env (module docstring). Attributes: ``device`` (the current
    TrueDevice, None for the nominal one), ``device_id`` (its 12-hex id, ``"nominal"``) and
    ``device_code`` (the same as an int, 0 nominal: ``info["device_id"]`` of every step)."""

    def __init__(self, device_errors, resample_device: bool, params: MEPaMParams, camera: PinholeCamera) -> None:
        check_device_arguments(device_errors, resample_device)
        spec = as_device_errors(device_errors)
        self.params, self.camera, self.resample = params, camera, bool(resample_device)
        self.fixed = spec if isinstance(spec, TrueDevice) else None
        self.errors = None if isinstance(spec, TrueDevice) or spec.is_none else spec
        self.device: TrueDevice | None = None
        self.encoders = Encoders(None)
        self._line_models: list = []
        self._base_gates: dict = {}  # id(source) -> its TrackingGateParams before any device term

    @property
    def active(self) -> bool:
        return self.fixed is not None or self.errors is not None

    @property
    def device_id(self) -> str:
        return "nominal" if self.device is None else self.device.device_id

    @property
    def device_code(self) -> int:
        """``device_id`` as an integer (48 bits; 0 for the nominal device): ``info["device_id"]``."""
        return 0 if self.device is None else int(self.device.device_id, 16)

    def reset(self, sim, source, rng: np.random.Generator, override: TrueDevice | None = None) -> None:
        """Choose this episode's device (``override``: ``reset(options={"device": ...})``), put it into
        ``sim`` and ``source`` (before ``sim.set_pose``)."""
        if override is not None and not self.active:
            raise ValueError("options['device'] needs an env built with device_errors other than 'none' "
                             "(a preset, DeviceErrors or TrueDevice)")
        if not self.active:
            return
        if override is not None:
            dev = override
        elif self.fixed is not None:
            dev = self.fixed
        elif self.device is None or self.resample:
            dev = self.errors.sample(rng.spawn(1)[0], self.params, self.camera)
        else:
            dev = self.device
        if dev is not self.device:
            apply_device(sim, dev, self.camera)
            self.device = dev
            self.encoders = Encoders(dev, sim)
            declared = self.errors if override is None and self.errors is not None else declared_errors(dev)
            self._hook_source(source, dev, declared)

    def _hook_source(self, source, dev: TrueDevice, declared: DeviceErrors | None) -> None:
        for s in (source, getattr(source, "inner", None)):
            if s is not None and hasattr(s, "line_model"):
                s.line_model = TrueLineModel(dev, s.noise)
            est = getattr(s, "estimator", None)
            if est is not None:  # the gate's model-error term, from the declared magnitudes (device.gate_model)
                est.model_sigma_px = model_sigma_px(declared, est.camera)
            gate = getattr(s, "gate", None)
            if isinstance(gate, TrackingGate):  # the model error also moves the estimate between frames
                base = self._base_gates.setdefault(id(s), gate.params)
                extra = model_vertex_noise_m(declared)
                params = base if extra == 0.0 else replace(base, noise_m=math.hypot(base.noise_m, extra))
                if params != gate.params:
                    s.gate = TrackingGate(params)
            if s is not None and hasattr(s, "extraction_settings"):  # rendered frames: free-line refit
                s.extraction_settings = None if declared is None or declared.is_none else \
                    replace(DEFAULT_SETTINGS, free_direction_fallback=True)

    def read(self, q_true: np.ndarray) -> np.ndarray:
        """Encoder readings of the true motor angles (``q_true`` itself for the nominal device)."""
        return q_true if self.encoders.ideal else self.encoders.read(q_true)

    def summary(self) -> dict:
        """``info["device"]`` at reset (``info_mode="full"``): the device's description, with its hex id."""
        out = {"device_id": "nominal"} if self.device is None else self.device.summary()
        out["device_code"] = self.device_code
        return out


__all__ = ["DeviceModel", "DeviceErrors", "check_device_arguments"]
