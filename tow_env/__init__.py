"""tow_env: vertical dynamics of a towbarless aircraft towing system as a Gymnasium environment.

The physics (``params``, ``model``, ``linear``, ``integrate``, ``road``, ``simulate``) is numpy and
scipy only; see ``docs/model.md`` for every equation and parameter source.
"""

from . import road
from .linear import LinearModel, linear_matrices, modal_frequencies
from .model import DOF_NAMES, ELEMENT_NAMES, ROAD_WHEELS, build_model
from .params import CONSTRAINT_MODES, ClampParams, TowingParams
from .simulate import RMS_KEYS, SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "CONSTRAINT_MODES",
    "ClampParams",
    "DOF_NAMES",
    "ELEMENT_NAMES",
    "LinearModel",
    "RMS_KEYS",
    "ROAD_WHEELS",
    "SimulationResult",
    "TowingParams",
    "build_model",
    "linear_matrices",
    "modal_frequencies",
    "road",
    "simulate",
]
