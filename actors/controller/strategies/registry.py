"""The registry of exploration strategies: a strategy is one module of this package.

A class with a ``name`` that derives from ``Strategy`` registers itself when its module is
imported, and the modules of this package are imported the first time the registry is asked
(``pkgutil``): a new file here is a new ``--strategy`` choice, a new ``[ROBOT] strategy`` value,
a row of docs/strategies.md and a line of ``bench.strategies``, with no line added elsewhere.
Its docstring's first line is its description; its class attributes say what runs it.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any, ClassVar, Protocol

from actors.controller.cellmap import CellMap
from world.enums import Compass
from actors.registry import register
from bridge.messages import CellMapSnapshot, ControllerConfig, Decision, Frame, RunResult, TreeSnapshot
from world.dimensions import Cell

_REGISTRY: dict[str, type[Strategy]] = {}
_discovery = "not started"


class RunController(Protocol):
    """One run of a controller, fed one frame per tick (what the controller actor drives)."""

    result: RunResult | None

    @property
    def finished(self) -> bool: ...

    def step(self, frame: Frame) -> tuple[float, float]:
        """The wheel speeds (left, right rad/s) answering this frame."""
        ...

    def refuse(self, frame: Frame) -> str | None:
        """Why this frame is impossible (it is then never handled), or None."""
        ...

    def tick(self, frame: Frame) -> tuple[float, float]:
        """The wheel speeds answering a frame the gate admitted."""
        ...

    def drain_events(self) -> list[Decision | TreeSnapshot | CellMapSnapshot]: ...

    def configure(self, config: ControllerConfig) -> None:
        """Hot reload; ValueError (one line) if refused."""
        ...

    def abort(self, reason: str) -> None: ...


class ControllerFactory(Protocol):
    """A controller class: built from the run's configuration alone."""

    __name__: str
    __module__: str

    def __call__(self, *, config: ControllerConfig) -> RunController: ...


class CellDecider(Protocol):
    """What the cell controller asks of a cell-map strategy, once per cell the robot reaches
    (the cell's four sides already sensed into the map): which side to leave through."""

    priority: list[Compass]
    """The configured priority list (ties are broken by it; a hot reload replaces it)."""

    @property
    def mode(self) -> str:
        """The phase, for the Decision messages (EXPLORING, ESCAPING, RETURNING, SPEED_RUN)."""
        ...

    @property
    def final(self) -> bool:
        """Whether passing the exit gate now ends the run."""
        ...

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        """The side of cell to leave through (an open one); ControllerFailure when none is left.

        came_from is the side the robot entered cell by (None at the start); heading the way it
        faces."""
        ...


class Strategy:
    """A way of exploring a maze; a subclass with a ``name`` is registered under it."""

    name: ClassVar[str]
    """What ``--strategy`` and ``[ROBOT] strategy`` call it: lower-case letters, digits, '_'."""
    description: ClassVar[str]
    """Its docstring's first paragraph (set on registration)."""
    controller: ClassVar[ControllerFactory]
    """The controller class that runs it (actors.controller.core.Controller, CellController...)."""
    loops: ClassVar[bool] = True
    """Whether it explores mazes with loops (False: perfect mazes only)."""
    knows_goal: ClassVar[bool] = False
    """Whether it heads for the maze file's G cells (the configuration's goal_cells)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__ and not hasattr(cls, "controller"):
            raise TypeError(f"strategy {cls.__module__}.{cls.__qualname__}: needs a controller (the class that runs it)")
        register(cls, _REGISTRY, what="strategy")

    @classmethod
    def for_cells(cls, *, config: ControllerConfig, priority: list[Compass]) -> CellDecider:
        """The decider the cell controller asks at every cell; ValueError (one line) if this
        strategy is not a cell-map one or cannot run with config."""
        raise ValueError(f"strategy {cls.name!r} is not a cell-map strategy (it runs on {cls.controller.__name__})")


def strategies() -> dict[str, type[Strategy]]:
    """Every registered strategy by name: the default first, then by name."""
    _discover()
    default = ControllerConfig().strategy
    return dict(sorted(_REGISTRY.items(), key=lambda item: (item[0] != default, item[0])))


def strategy_names() -> tuple[str, ...]:
    """The names of every registered strategy."""
    return tuple(strategies())


def strategy_class(name: str) -> type[Strategy]:
    """The strategy called name, or the class a ``package.module:Class`` reference names (imported
    from sys.path, so a strategy of one's own may live outside this package); ValueError (one
    line) naming the registered ones, or what is wrong with the reference."""
    if ":" in name:
        return _imported(name)
    try:
        return strategies()[name]
    except KeyError:
        raise ValueError(f"unknown strategy {name!r} (registered: {', '.join(strategy_names())})") from None


def _imported(reference: str) -> type[Strategy]:
    """The Strategy class of a ``package.module:Class`` reference; ValueError (one line)."""
    module_name, _, class_name = reference.partition(":")
    if not module_name or not class_name:
        raise ValueError(f"strategy {reference!r}: not package.module:Class")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise ValueError(f"strategy {reference!r}: no module {exc.name!r} on the Python path "
                         "(add its folder to PYTHONPATH)") from None
    except Exception as exc:  # the user's module failed while it was imported: say how, in one line
        raise ValueError(f"strategy {reference!r}: importing {module_name} failed: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, class_name, None)
    if cls is None:
        raise ValueError(f"strategy {reference!r}: module {module_name} has no {class_name}")
    if not (isinstance(cls, type) and issubclass(cls, Strategy) and hasattr(cls, "controller")):
        raise ValueError(f"strategy {reference!r}: {class_name} is not a Strategy subclass with a controller "
                         "(docs/strategies.md)")
    return cls


def make_controller(config: ControllerConfig) -> RunController:
    """The controller of a run of config.strategy; ValueError (one line) if it cannot run."""
    return strategy_class(config.strategy).controller(config=config)


def make_strategy(config: ControllerConfig, priority: list[Compass]) -> CellDecider:
    """The cell-map decider config.strategy names; ValueError (one line) if it cannot run."""
    return strategy_class(config.strategy).for_cells(config=config, priority=priority)


def strategy_table() -> str:
    """The markdown table of docs/strategies.md: one row per registered strategy."""
    default = ControllerConfig().strategy
    rows = ["| strategy | mazes | knows the goal | run by | what it does |", "|---|---|---|---|---|"]
    for name, cls in strategies().items():
        runner = f"{cls.controller.__module__.removeprefix('actors.controller.')}.{cls.controller.__name__}"
        rows.append(" | ".join((
            f"| `{name}`" + (" (default)" if name == default else ""),
            "any" if cls.loops else "perfect (no loops)",
            "the `G` cells" if cls.knows_goal else "no",
            f"`{runner}`",
            f"{cls.description} |",
        )))
    return "\n".join(rows) + "\n"


def _discover() -> None:
    """Import every module of this package once, so that each strategy class registers."""
    global _discovery
    if _discovery != "not started":
        return  # done, or under way (a strategy module asking the registry while it is imported)
    _discovery = "under way"
    package = importlib.import_module(__name__.rpartition(".")[0])
    try:
        for module in pkgutil.iter_modules(package.__path__):
            if not module.name.startswith("_"):
                importlib.import_module(f"{package.__name__}.{module.name}")
    except BaseException:
        _discovery = "not started"
        raise
    _discovery = "done"
