"""Gymnasium environments on the towing model: ``TowSlipOutEnv`` and its native vector env.

``TowSlipOutSB3VecEnv`` (the Stable-Baselines3 adapter) is imported lazily, so that importing
``tow_env`` does not import torch.
"""

from .towing import TowSlipOutEnv
from .vector import TowSlipOutVectorEnv

__all__ = ["TowSlipOutEnv", "TowSlipOutVectorEnv", "TowSlipOutSB3VecEnv"]


def __getattr__(name: str):
    if name == "TowSlipOutSB3VecEnv":
        from .sb3 import TowSlipOutSB3VecEnv

        return TowSlipOutSB3VecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
