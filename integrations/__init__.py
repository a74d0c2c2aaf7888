"""TowSlipOut-v0 in other RL libraries: Ray RLlib and Tune, TorchRL, CleanRL-style loops, rl-zoo3.

Scripts run from a checkout, e.g. ``python -m integrations.rllib_ppo``; ``docs/integrations.md``
gives each one-liner with its measured time. Libraries come from the optional extras
``[ray]``, ``[torchrl]`` and ``[zoo]``; the CleanRL-style rollout needs only gymnasium.
"""
