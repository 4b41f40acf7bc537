"""The report's motion primitives as a discrete action set, and the observation vector.

A discrete action is one decision pair [Command, Compass] of SPEC §5: ``START``, ``STOP``,
``BALANCE`` and ``RUN``, ``ROTATE``, ``GO_TO_JUNCTION`` toward each compass point (15 in all,
``ACTIONS``). An observation is a frame as a vector (``OBS_*`` indices): front, left and right
distances in metres (``OPEN``, -1.0, where the frame says None: no reading inside the sensor
window), the yaw in compass degrees and the gate (1.0 on the exit gate).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from actors.controller.enums import Pair
from bridge.messages import Frame
from world.enums import Command, Compass

ACTIONS: tuple[tuple[str, str | None], ...] = (
    ("START", None), ("STOP", None), ("BALANCE", None),
    *(("RUN", c.name) for c in Compass),
    *(("ROTATE", c.name) for c in Compass),
    *(("GO_TO_JUNCTION", c.name) for c in Compass),
)
"""Discrete action k -> its decision pair by names."""
_INDEX: dict[tuple[str, str | None], int] = {pair: k for k, pair in enumerate(ACTIONS)}

OBS_FRONT, OBS_LEFT, OBS_RIGHT, OBS_YAW, OBS_GATE = range(5)
OPEN = -1.0
"""An observed distance that is no reading: the frame's None (open, or under the window)."""

Observation = npt.NDArray[np.float64]


def action_of(pair: Pair) -> int:
    """The discrete action of a decision pair (Command, Compass or None)."""
    command, compass = pair
    return _INDEX[command.name, None if compass is None else compass.name]


def pair_of(action: int) -> Pair:
    """The decision pair of a discrete action; ValueError naming the action if out of range."""
    if not 0 <= int(action) < len(ACTIONS):
        raise ValueError(f"action {action!r}: a discrete action is 0..{len(ACTIONS) - 1}")
    command, compass = ACTIONS[int(action)]
    return Command[command], None if compass is None else Compass[compass]


def observation_of(frame: Frame) -> Observation:
    """The observation vector of a frame."""
    def dist(value: float | None) -> float:
        return OPEN if value is None else value

    return np.array([dist(frame.front_m), dist(frame.left_m), dist(frame.right_m), frame.yaw_deg,
                     1.0 if frame.gate else 0.0], dtype=np.float64)


def frame_of_observation(obs: Observation, *, seq: int = 0, t_s: float = 0.0) -> Frame:
    """The frame an observation vector stands for (OPEN back to None)."""
    def dist(value: float) -> float | None:
        return None if value < 0.0 else float(value)

    return Frame(seq=seq, t_s=t_s, front_m=dist(obs[OBS_FRONT]), left_m=dist(obs[OBS_LEFT]),
                 right_m=dist(obs[OBS_RIGHT]), yaw_deg=float(obs[OBS_YAW]), gate=bool(obs[OBS_GATE] > 0.5))
