"""tow_env: vertical dynamics of a towbarless aircraft towing system as a Gymnasium environment.

The physics (``params``, ``model``, ``linear``, ``integrate``, ``road``, ``simulate``) is numpy and
scipy only; see ``docs/model.md`` for every equation and parameter source.
"""

from . import road
from .envs import TowSlipOutEnv, TowSlipOutVectorEnv
from .linear import ACTION_INPUTS, LinearModel, StateSpace, linear_matrices, linearize, modal_frequencies
from .model import DOF_NAMES, ELEMENT_NAMES, ROAD_WHEELS, build_model
from .params import CONSTRAINT_MODES, ClampParams, CradleParams, TowingParams
from .simulate import RMS_KEYS, SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "ACTION_INPUTS",
    "CONSTRAINT_MODES",
    "ClampParams",
    "CradleParams",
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
    """Register TowSlipOut-v0 with gymnasium (once), so ``gymnasium.make("tow_env:TowSlipOut-v0")``
    and ``gymnasium.make_vec`` work; Gymnasium 1.x reads no entry-point group, only this import."""
    import gymnasium

    if "TowSlipOut-v0" not in gymnasium.registry:
        gymnasium.register(
            id="TowSlipOut-v0",
            entry_point="tow_env.envs.towing:TowSlipOutEnv",
            vector_entry_point="tow_env.envs.vector:TowSlipOutVectorEnv",
            max_episode_steps=1000,  # 20 s at the default 50 Hz control rate
        )


_register_envs()
