"""Exploration strategies, one module each: the report's tree search, Trémaux, flood fill...

``registry`` finds them (docs/strategies.md): ``strategy_names()`` for the choices,
``make_controller(config)`` for the controller that runs ``config.strategy``. Cell-map
strategies derive from ``cell.CellStrategy``. ``python -m actors.controller.strategies`` prints
the table of docs/strategies.md.
"""

from __future__ import annotations

from actors.controller.strategies.registry import (
    CellDecider, RunController, Strategy, make_controller, make_strategy, strategies, strategy_class,
    strategy_names, strategy_table,
)

__all__ = [
    "CellDecider", "RunController", "Strategy", "make_controller", "make_strategy", "strategies",
    "strategy_class", "strategy_names", "strategy_table",
]
