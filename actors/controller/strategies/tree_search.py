"""The report's tree search as a registered strategy; actors.controller.core implements it."""

from __future__ import annotations

from typing import ClassVar

from actors.controller.core import Controller
from actors.controller.strategies.registry import ControllerFactory, Strategy


class TreeSearch(Strategy):
    """The report's tree search; on a maze with loops the run ends at the first loop, saying so."""

    name = "tree"
    controller: ClassVar[ControllerFactory] = Controller
    loops = False
