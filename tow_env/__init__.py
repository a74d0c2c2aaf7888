"""tow_env: vertical dynamics of a towbarless aircraft towing system as a Gymnasium environment.

The physics (``params``, ``model``, ``linear``, ``integrate``, ``road``, ``simulate``) is numpy and
scipy only; see ``docs/model.md`` for every equation and parameter source.
"""

from . import road
from .envs import TowSlipOutEnv, TowSlipOutVectorEnv
from .linear import ACTION_INPUTS, LinearModel, StateSpace, linear_matrices, linearize, modal_frequencies
from .model import DOF_NAMES, ELEMENT_NAMES, ROAD_WHEELS, build_model
from .params import CONSTRAINT_MODES, ClampParams, CradleParams, LongitudinalParams, TowingParams
from .simulate import RMS_KEYS, SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "ACTION_INPUTS",
    "CONSTRAINT_MODES",
    "ClampParams",
    "CradleParams",
    "LongitudinalParams",
    "DOF_NAMES",
    "ELEMENT_NAMES",
    "LinearModel",
    "RMS_KEYS",
    "ROAD_WHEELS",
    "SimulationResult",
    "StateSpace",
    "TowSlipOutEnv",
    "TowSlipOutVectorEnv",
    "TowingParams",
    "build_model",
    "linear_matrices",
    "linearize",
    "modal_frequencies",
    "road",
    "simulate",
]


def _register_envs() -> None:
    """Register the tasks (``tow_env.tasks``: TowSlipOut-v0 and the others) with gymnasium."""
    from .tasks import register

    register()


_register_envs()
