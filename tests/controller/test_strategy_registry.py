"""The strategy registry: a strategy is one file of actors/controller/strategies/, and every list of
strategies (launch's --strategy, [ROBOT] strategy, the controller's choice, docs/strategies.md)
is the registry's. A new file is tried in a copy of the project, with real processes."""

from __future__ import annotations

import json
import os
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import actors.controller.strategies as package
from actors.agent.config import SPECS
from actors.controller.cell_controller import CellController
from actors.controller.core import Controller
from actors.controller.strategies import make_controller, strategies, strategy_class, strategy_names, strategy_table
from actors.controller.strategies.cell import CellStrategy
from actors.controller.strategies.floodfill import Floodfill
from actors.controller.strategies.micromouse import Micromouse
from actors.controller.strategies.registry import Strategy
from actors.controller.strategies.tremaux import Tremaux
from bridge.messages import ControllerConfig
from bridge.session import free_loopback_endpoint
from tests.conftest import ROOT
DOCS = ROOT / "docs" / "strategies.md"
TABLE_START = "<!-- the registry's table: python -m actors.controller.strategies -->\n"
TABLE_END = "<!-- end of the registry's table -->\n"
WALL_FOLLOWER = '''"""The right-hand rule, as a strategy of its own file."""

from __future__ import annotations

from actors.controller.cellmap import CellMap
from actors.controller.enums import Compass
from actors.controller.strategies.cell import CellStrategy
from world.maze_file import Cell


class WallFollower(CellStrategy):
    """The right-hand rule: keep a wall on the right; perfect mazes, the exit unknown."""

    name = "wallfollower"
    loops = False

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        return next(s for s in (heading.right, heading, heading.left, heading.opposite) if cmap.is_open(cell, s))
'''
"""A strategy none of the project's files knows of."""
WALL_FOLLOWER_ROW = ("| `wallfollower` | perfect (no loops) | no | `cell_controller.CellController` | "
                     "The right-hand rule: keep a wall on the right; perfect mazes, the exit unknown. |")


def test_the_built_in_strategies_say_what_runs_them() -> None:
    ways = strategies()
    assert list(ways) == ["tree", "floodfill", "micromouse", "tremaux"]  # the default first
    assert ways["tree"].controller is Controller and not ways["tree"].loops
    assert ways["tremaux"] is Tremaux and Tremaux.controller is CellController and Tremaux.loops
    assert ways["floodfill"] is Floodfill and Floodfill.knows_goal and not Tremaux.knows_goal
    assert ways["micromouse"] is Micromouse and Micromouse.knows_goal and Micromouse.controller is CellController
    for cls in ways.values():
        assert cls.description.endswith(".") and "\n" not in cls.description


def test_the_controller_of_a_run_is_the_one_its_strategy_names() -> None:
    assert type(make_controller(ControllerConfig(strategy="tree"))) is Controller
    ctl = make_controller(ControllerConfig(strategy="tremaux"))
    assert isinstance(ctl, CellController) and isinstance(ctl.strategy, Tremaux)
    ctl = make_controller(ControllerConfig(strategy="floodfill", start_cell=(1, 0), goal_cells=[(3, 3)]))
    assert isinstance(ctl, CellController) and isinstance(ctl.strategy, Floodfill)
    with pytest.raises(ValueError, match="^strategy floodfill needs goal_cells"):
        make_controller(ControllerConfig(strategy="floodfill"))


def test_an_unknown_strategy_is_refused_in_one_line_naming_the_registered_ones() -> None:
    with pytest.raises(ValueError) as info:
        make_controller(ControllerConfig(strategy="bogus"))
    assert str(info.value) == "unknown strategy 'bogus' (registered: tree, floodfill, micromouse, tremaux)"


def test_launch_and_the_config_offer_the_registered_strategies() -> None:
    from launch import build_parser

    option = next(a for a in build_parser()._actions if "--strategy" in a.option_strings)
    assert option.help is not None and all(f"{name}: " in option.help for name in strategy_names())
    spec = SPECS["ROBOT", "strategy"]
    assert all(spec.parse(name, base=ROOT) == name for name in strategy_names())
    assert spec.expected == f"one of {', '.join(strategy_names())}, or package.module:Class"


def test_the_table_of_docs_strategies_is_the_registrys() -> None:
    text = DOCS.read_text(encoding="utf-8")
    assert text.count(TABLE_START) == 1 and text.count(TABLE_END) == 1
    committed = text.split(TABLE_START)[1].split(TABLE_END)[0]
    assert committed == strategy_table(), "docs/strategies.md: paste `python -m actors.controller.strategies`"


@pytest.mark.parametrize("module", sorted(m.name for m in pkgutil.iter_modules(package.__path__)))
def test_each_module_of_the_package_imports_first_in_a_fresh_interpreter(module: str) -> None:
    """No import cycle: any module of the package can be the first imported, and then the
    registry holds every strategy."""
    done = subprocess.run(
        [sys.executable, "-c", f"import actors.controller.strategies.{module}\n"
         "from actors.controller.strategies import strategy_names\nprint(*strategy_names())"],
        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == list(strategy_names())


def test_a_strategy_without_a_docstring_or_with_a_taken_name_is_refused() -> None:
    before = strategies()
    with pytest.raises(TypeError, match="needs a docstring"):
        type("Undocumented", (CellStrategy,), {"name": "undocumented"})
    with pytest.raises(TypeError, match="'tremaux' is defined twice: actors.controller.strategies.tremaux and "):
        type("Again", (CellStrategy,), {"name": "tremaux", "__doc__": "Trémaux again."})
    with pytest.raises(TypeError, match="must be lower-case letters"):
        type("Shouting", (CellStrategy,), {"name": "Wall Follower", "__doc__": "Shouted."})
    with pytest.raises(TypeError, match="needs a controller"):
        type("Unrun", (Strategy,), {"name": "unrun", "__doc__": "Nothing runs it."})
    assert strategies() == before


def project_copy(tmp_path: Path) -> Path:
    """The project's code, config and mazes in tmp_path/project, whose launch.py imports them."""
    copy = tmp_path / "project"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("actors", "bridge", "world", "mazes"):
        shutil.copytree(ROOT / folder, copy / folder, ignore=ignore)
    for file in ("launch.py", "config.conf"):
        shutil.copy2(ROOT / file, copy / file)
    return copy


def run_in(copy: Path, *argv: str, timeout_s: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *argv], cwd=copy, capture_output=True, text=True, timeout=timeout_s)


def test_a_new_strategy_file_is_a_choice_everywhere(tmp_path: Path) -> None:
    copy = project_copy(tmp_path)
    (copy / "actors" / "controller" / "strategies" / "wallfollower.py").write_text(WALL_FOLLOWER, encoding="utf-8")
    registered = [*strategy_names(), "wallfollower"]

    helped = run_in(copy, "launch.py", "--help")
    assert helped.returncode == 0, helped.stderr
    words = " ".join(helped.stdout.split())
    assert "--strategy NAME|MODULE:CLASS" in words
    assert "wallfollower: The right-hand rule: keep a wall on the right; perfect mazes, the exit unknown" in words

    table = run_in(copy, "-m", "actors.controller.strategies")
    assert table.returncode == 0, table.stderr
    assert table.stdout.splitlines()[2:] == [*strategy_table().splitlines()[2:], WALL_FOLLOWER_ROW]

    bad = run_in(copy, "launch.py", "--strategy", "bogus")
    assert bad.returncode == 2 and "wallfollower" in bad.stderr and len(bad.stderr.splitlines()) == 1

    config = copy / "config.conf"
    shipped = config.read_text(encoding="utf-8")
    assert "\nstrategy = tree\n" in shipped
    config.write_text(shipped.replace("\nstrategy = tree\n", "\nstrategy = bogus\n"), encoding="utf-8")
    refused = run_in(copy, "launch.py", "--body", "kinematic", "--out", str(tmp_path / "refused"))
    assert refused.returncode == 2
    assert refused.stderr == (f"launch: {config.resolve()}: [ROBOT] strategy = bogus: unknown strategy 'bogus' "
                              f"(registered: {', '.join(registered)})\n")

    # Taken by name from the config file: the controller actor, in its own process, runs it.
    config.write_text(shipped.replace("\nstrategy = tree\n", "\nstrategy = wallfollower\n"), encoding="utf-8")
    out = tmp_path / "run"
    solved = run_in(copy, "launch.py", "--body", "kinematic", "--out", str(out), "--listen", free_loopback_endpoint(),
                    "--store", str(tmp_path / "store.jsonl"), "--robot", "wallfollower", timeout_s=120)
    assert solved.returncode == 0, solved.stderr[-2000:]
    record = json.loads((out / "run.json").read_text())
    assert (record["strategy"], record["solved"], record["collisions"]) == ("wallfollower", True, 0)
    assert record["cell_map"] is not None  # the cell controller ran it
    controller_log = (out / "logs" / "controller.log").read_text()
    assert "cell controller started: strategy wallfollower" in controller_log



EXAMPLE_START, EXAMPLE_END = "<!-- wall follower example -->\n```python\n", "```\n<!-- end of the wall follower example -->"


def outside_strategy(tmp_path: Path) -> Path:
    """docs/strategies.md's wall follower, as its own file in tmp_path/my_strategies (not a package
    of the project): the folder to put on PYTHONPATH."""
    text = DOCS.read_text(encoding="utf-8")
    assert text.count(EXAMPLE_START) == 1 and text.count(EXAMPLE_END) == 1
    folder = tmp_path / "outside"
    (folder / "my_strategies").mkdir(parents=True)
    (folder / "my_strategies" / "wall_follower.py").write_text(
        text.split(EXAMPLE_START)[1].split(EXAMPLE_END)[0], encoding="utf-8")
    return folder


REFERENCE_OUTSIDE = "my_strategies.wall_follower:WallFollower"


def test_a_strategy_outside_the_project_solves_a_generated_maze_through_launch(tmp_path: Path) -> None:
    from world.generator import generate_maze
    from world.maze_file import format_maze

    folder = outside_strategy(tmp_path)
    maze = tmp_path / "gen_7x6_s11.txt"
    maze.write_text(format_maze(generate_maze(width=7, height=6, seed=11)), encoding="utf-8")
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(folder)}
    done = subprocess.run(
        [sys.executable, "launch.py", "--body", "kinematic", "--maze", str(maze), "--strategy", REFERENCE_OUTSIDE,
         "--out", str(out), "--listen", free_loopback_endpoint(), "--store", str(tmp_path / "store.jsonl")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((out / "run.json").read_text())
    assert (record["strategy"], record["solved"], record["collisions"]) == (REFERENCE_OUTSIDE, True, 0)
    assert record["cell_map"] is not None  # the cell controller ran it
    assert f"cell controller started: strategy {REFERENCE_OUTSIDE}" in (out / "logs" / "controller.log").read_text()


@pytest.mark.parametrize(("reference", "reason"), [
    ("no_such_package.mod:Class", "no module 'no_such_package' on the Python path"),
    ("my_strategies.wall_follower:Nothing", "module my_strategies.wall_follower has no Nothing"),
    ("my_strategies.wall_follower:CellMap", "CellMap is not a Strategy subclass"),
    ("my_strategies.wall_follower:", "not package.module:Class"),
])
def test_a_bad_strategy_reference_is_one_line_before_anything_starts(tmp_path: Path, reference: str,
                                                                      reason: str) -> None:
    folder = outside_strategy(tmp_path)
    done = subprocess.run([sys.executable, "launch.py", "--body", "kinematic", "--strategy", reference,
                           "--out", str(tmp_path / "run")], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(folder)},
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and len(done.stderr.splitlines()) == 1, done.stderr
    assert done.stderr.startswith(f"launch: --strategy {reference}: strategy {reference!r}: ") and reason in done.stderr
    assert not (tmp_path / "run").exists()


def test_a_config_file_names_a_strategy_outside_the_project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from actors.agent.config import load_config

    monkeypatch.syspath_prepend(str(outside_strategy(tmp_path)))
    config = tmp_path / "mine.conf"
    config.write_text(f"[ROBOT]\nstrategy = {REFERENCE_OUTSIDE}\n", encoding="utf-8")
    before = strategies()
    assert load_config(config).robot.strategy == REFERENCE_OUTSIDE
    assert strategy_class(REFERENCE_OUTSIDE).__name__ == "WallFollower" and strategies() == before
