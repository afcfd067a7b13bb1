"""MuJoCo simulation of the MEPaM: model builder (``model``), the simulator that drives and renders
it (``simulator``), the one read layer over its state (``physics``), the user's hand (``hand``).

>>> from mepam_env.sim import build_model, MEPaMSim, HandParams
>>> sim = MEPaMSim()                       # at the home pose (paper's X_d0)
>>> sim.step([0.0] * 6, n=10)              # motor torques, N m
"""

from .hand import DEFAULT_HAND, HandParams
from .model import DEFAULT_OPTIONS, SimOptions, build_model, build_spec, facet_sagitta_px
from .physics import ACTUATOR_NAMES, Physics
from .simulator import MEPaMSim

__all__ = [
    "ACTUATOR_NAMES", "DEFAULT_HAND", "DEFAULT_OPTIONS", "HandParams", "MEPaMSim", "Physics", "SimOptions", "build_model",
    "build_spec", "facet_sagitta_px",
]
