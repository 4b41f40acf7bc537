"""The finish line: the car's three IR line sensors all over a black tape.

Polarity is explicit: the Freenove modules drive their output high over black (the vendor's
``LineSensor.value`` 1), while gpiozero's ``LineSensor.line_detected`` means the pin is low —
the inverse. So the pins are plain inputs whose active level is the tape's level.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gpiozero import DigitalInputDevice


class Tape:
    """The three IR line sensors (BCM GPIO 14, 15, 23 on the kit)."""

    def __init__(self, *, pins: Sequence[int] = (14, 15, 23), tape_level_high: bool = True,
                 pin_factory: Any = None) -> None:
        self._inputs = [DigitalInputDevice(p, pull_up=None, active_state=tape_level_high, pin_factory=pin_factory)
                        for p in pins]

    def over(self) -> tuple[bool, ...]:
        """Per sensor, whether it sees the tape."""
        return tuple(bool(d.is_active) for d in self._inputs)

    def on_tape(self) -> bool:
        """All three see the tape: the goal."""
        return all(self.over())

    def close(self) -> None:
        for device in self._inputs:
            device.close()
