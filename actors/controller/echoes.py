"""Openings confirmed over a few frames: an ultrasonic ranger that misses one echo is not a door.

A real HC-SR04 now and then hears no echo, and a wide beam catches far corners of a side
corridor; either way one frame may call a wall open. ``EchoFilter`` passes a reading on as
open (None) only once the sensor has read open for ``frames`` frames in a row (the configuration's
``confirm_frames``: 1 for exact rays, ``CONFIRM_FRAMES`` for ultrasonic rangers); until
then it passes on the last wall it read. A side reading beyond ``SIDE_OPEN_M`` counts as open:
no side wall of a corridor is that far from a sensor at the corridor centre (the sides of a
0.45-0.50 m corridor add up to at most 0.42 m).
"""

from __future__ import annotations

import msgspec

from bridge.messages import Frame

CONFIRM_FRAMES = 6
"""Frames in a row a sensor must read open before the controller believes it: a ranger holds a
lost echo until its next firing, so n echoes lost in a row (60 ms cycles, 50 ms frames) span
at most n + 1 frames. At 2 % lost, three in a row happen about once in 125,000 firings, several
times in a long series of runs, and would read as an opening over four frames where the wall
goes on: six frames stand four in a row (once in six million firings)."""
SIDE_OPEN_M = 0.30
"""A side reading beyond this is an opening (a far corner of the side corridor), not a wall."""


class EchoFilter:
    """Frames whose open readings have held for ``frames`` frames."""

    def __init__(self, *, frames: int = CONFIRM_FRAMES) -> None:
        self.frames = frames
        self._open_for = {"front_m": frames, "left_m": frames, "right_m": frames}
        self._last: dict[str, float | None] = {"front_m": None, "left_m": None, "right_m": None}

    def confirm(self, frame: Frame) -> Frame:
        """The frame with each unconfirmed opening replaced by that sensor's last wall."""
        out: dict[str, float | None] = {}
        for name in ("front_m", "left_m", "right_m"):
            value: float | None = getattr(frame, name)
            if value is not None and name != "front_m" and value > SIDE_OPEN_M:
                value = None
            if value is None:
                self._open_for[name] += 1
                out[name] = None if self._open_for[name] >= self.frames else self._last[name]
            else:
                self._open_for[name] = 0
                self._last[name] = out[name] = value
        if all(out[name] == getattr(frame, name) for name in out):
            return frame  # the common case: nothing to confirm, no copy
        return msgspec.structs.replace(frame, **out)
