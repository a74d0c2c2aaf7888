"""Action channels as data: each channel's actuator kind and the model input it drives; action sets.

An action set is a tuple of channel names; its actions are those channels in that order. The
engine (``envs/step.py``: which actuator moves which rod, where the active force comes from), the
observation names, ``linearize``, the agents and every CLI's ``choices`` read ``ACTION_SETS``, so a
new action set is one entry here (``register_action_set``; ``tests/test_channels.py`` adds one).
Ranges, lags and rate limits are the actuator kind's (``envs/actuators.py``, ``DEFAULT_ACTUATORS``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Channel:
    """One action channel."""

    name: str
    kind: str
    """Actuator kind, ``"preload"``, ``"angle"`` or ``"active"``: its range, lag and rate (``actuators``)."""
    drives: str
    """Model input: ``"rod_preload"``, ``"rod_angle"`` (of rod ``rod``) or ``"active_force"``."""
    rod: int = -1
    """0 (front) or 1 (rear) for a rod input, else -1."""
    description: str = ""


CHANNELS: dict[str, Channel] = {
    "front_preload": Channel("front_preload", "preload", "rod_preload", 0, "front rod preload (N)"),
    "rear_preload": Channel("rear_preload", "preload", "rod_preload", 1, "rear rod preload (N)"),
    "front_angle": Channel("front_angle", "angle", "rod_angle", 0, "front rod angle (deg)"),
    "rear_angle": Channel("rear_angle", "angle", "rod_angle", 1, "rear rod angle (deg)"),
    "active_force": Channel("active_force", "active", "active_force", -1, "active force at the clamp (N)"),
}

ACTION_SETS: dict[str, tuple[str, ...]] = {
    "clamp": ("front_preload", "rear_preload", "front_angle", "rear_angle"),
    "active": ("front_preload", "rear_preload", "front_angle", "rear_angle", "active_force"),
}
"""The paper's levers (``"clamp"``), and the same plus a vertical force at the clamp (``"active"``)."""

MAX_CHANNELS = 8  # step.MAX_ACT: channels the compiled step holds


def register_action_set(name: str, channels: tuple[str, ...]) -> tuple[str, ...]:
    """Add an action set (a name and its channels, each in ``CHANNELS`` at most once); returns it."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"an action set's name must be a non-empty string, got {name!r}")
    unknown = [c for c in channels if c not in CHANNELS]
    if unknown:
        raise ValueError(f"action set {name!r}: unknown channel(s) {unknown}; known: {list(CHANNELS)}")
    if len(set(channels)) != len(channels) or not channels or len(channels) > MAX_CHANNELS:
        raise ValueError(f"action set {name!r} needs 1 to {MAX_CHANNELS} distinct channels, got {channels}")
    drives = [(CHANNELS[c].drives, CHANNELS[c].rod) for c in channels]
    if len(set(drives)) != len(drives):
        raise ValueError(f"action set {name!r}: two channels drive the same model input")
    ACTION_SETS[name] = tuple(channels)
    return ACTION_SETS[name]


def channel_index(action_set: str, drives: str, rod: int = -1) -> int:
    """Position in ``action_set`` of the channel driving ``drives`` (of rod ``rod``), or -1."""
    for i, name in enumerate(ACTION_SETS[action_set]):
        c = CHANNELS[name]
        if c.drives == drives and c.rod == rod:
            return i
    return -1


def has_active_force(action_set: str) -> bool:
    """True if the action set drives the active force."""
    return channel_index(action_set, "active_force") >= 0
