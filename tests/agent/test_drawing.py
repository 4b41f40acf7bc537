"""Tree and trajectory drawings: the layout is tidy, colours follow the types, PNGs decode, mp-draw."""

from __future__ import annotations

import configparser
import json
import random
import re
from itertools import combinations
from pathlib import Path

import matplotlib.image
import pytest

from actors.agent.drawing import (
    TreeError,
    draw_trajectory,
    draw_tree,
    main,
    node_colour,
    tree_graph,
    tree_layout,
)
from tests.conftest import MAZE_1, REFERENCE
from world.geometry import build_world
from world.maze_file import load_maze

PUBLISHED = json.loads(REFERENCE.read_text(encoding="utf-8"))
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def random_tree(n_nodes: int, *, seed: int) -> dict[str, dict[str, str]]:
    """A tree_dict in the report's format with n_nodes nodes, grown at random free slots."""
    rng = random.Random(seed)
    tree: dict[str, dict[str, str]] = {"root": {}}
    free = [("root", slot) for slot in "LMR"]
    for k in range(2, n_nodes + 1):
        parent, slot = free.pop(rng.randrange(len(free)))
        name = f"{slot}_n{k}"
        tree[parent][name] = f"({slot} , {rng.choice('NESW')} , {rng.choice('OEDF')})"
        tree[name] = {}
        free += [(name, s) for s in "LMR"]
    return tree


def read_png(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG after checking its signature and decoding it."""
    assert path.read_bytes()[:8] == PNG_MAGIC
    pixels = matplotlib.image.imread(path)
    return pixels.shape[1], pixels.shape[0]


@pytest.mark.parametrize("run", sorted(PUBLISHED))
def test_published_tree_graph_has_every_node_with_its_type(run: str) -> None:
    ref = PUBLISHED[run]
    graph = tree_graph(ref["tree_dict"])
    types = dict(graph.nodes(data="type"))
    assert graph.number_of_nodes() == ref["number_of_nodes"]
    assert sum(t == "D" for t in types.values()) == ref["number_of_dead_end"]
    assert types["root"] == "root" and types["FINAL"] == "F"
    assert graph.edges["root", "M_n2"]["label"] == "(M , N , E)"


@pytest.mark.parametrize("tree", [PUBLISHED["Maze_1_SWEN_0"]["tree_dict"], PUBLISHED["Maze_1_NWES_0"]["tree_dict"],
                                  random_tree(60, seed=1), random_tree(60, seed=7)], ids=["SWEN", "NWES", "r1", "r7"])
def test_layout_is_tidy(tree: dict[str, dict[str, str]]) -> None:
    graph = tree_graph(tree)
    pos = tree_layout(graph)
    assert set(pos) == set(graph)
    assert pos["root"][1] == 0.0
    for parent, child in graph.edges:
        assert pos[child][1] == pos[parent][1] - 1.0  # children one level below their parent
    for a, b in combinations(graph, 2):  # no two nodes share a level within one column width
        if pos[a][1] == pos[b][1]:
            assert abs(pos[a][0] - pos[b][0]) >= 1.0
    for parent in graph:
        kids = sorted(graph.successors(parent), key=lambda k: "LMR".index(graph.edges[parent, k]["slot"]))
        if kids:
            xs = [pos[k][0] for k in kids]
            assert xs == sorted(xs)  # L, M, R from left to right
            assert pos[parent][0] == pytest.approx((xs[0] + xs[-1]) / 2)
    leaves = sorted(pos[n][0] for n in graph if not graph.out_degree(n))
    assert leaves == [float(i) for i in range(len(leaves))]  # leaves evenly spaced


def test_layout_of_a_deep_chain_does_not_recurse() -> None:
    tree = {"root": {"M_n2": "(M , N , E)"}}
    for k in range(2, 3000):
        tree[f"M_n{k}"] = {f"M_n{k + 1}": "(M , N , E)"}
    tree["M_n3000"] = {}
    pos = tree_layout(tree_graph(tree))
    assert pos["M_n3000"] == (0.0, -2999.0)


def test_colours_by_type() -> None:
    assert node_colour("root") == "#1b5e20"  # dark green
    assert node_colour("E") == "#66bb6a"  # green
    assert node_colour("O") == "#fdd835"  # yellow
    assert node_colour("D") == "#e53935"  # red
    assert node_colour("F") == "#1e88e5"  # blue
    assert len({node_colour(t) for t in ("root", "E", "O", "D", "F")}) == 5
    with pytest.raises(ValueError, match="'X'"):
        node_colour("X")


@pytest.mark.parametrize(
    ("tree", "fault"),
    [
        ([1, 2], "not a mapping"),
        ({"M_n2": {}}, "no 'root'"),
        ({"root": {"M_n2": "(M , N , Q)"}}, "'(M , N , Q)'"),
        ({"root": {"M_n2": "(M , N , E)", "M_n3": "(M , W , E)"}}, "two children in slot M"),
        ({"root": {"M_n2": "(M , N , E)"}, "M_n2": {"root": "(L , W , E)"}}, "'root' has more than one parent"),
        ({"root": {}, "L_n4": {}}, "'L_n4' is not reachable"),
        ({"root": {"M_n2": "(M , N , E)"}, "M_n2": []}, "tree_dict['M_n2'] is a list"),
    ],
)
def test_malformed_trees_are_refused_in_one_line(tree: object, fault: str) -> None:
    with pytest.raises(TreeError, match=re.escape(fault)) as info:
        tree_graph(tree)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)


def test_empty_tree_is_the_root_alone(tmp_path: Path) -> None:
    assert list(tree_graph({})) == ["root"]
    draw_tree({}, tmp_path / "empty.png")
    assert read_png(tmp_path / "empty.png")[0] > 400


def test_draw_published_and_60_node_trees(tmp_path: Path) -> None:
    sizes = {}
    for name, tree in [("SWEN", PUBLISHED["Maze_1_SWEN_0"]["tree_dict"]), ("r60", random_tree(60, seed=3))]:
        out = tmp_path / "sub" / f"{name}.png"
        draw_tree(tree, out, title=name)
        sizes[name] = read_png(out)
    swen_w, swen_h = sizes["SWEN"]
    assert swen_h > 2 * swen_w  # 28 levels, 5 leaves: a tall figure
    assert 30 * 60 < swen_h < 6000  # ~60+ px per level, and not absurd
    leaves = sum(1 for kids in random_tree(60, seed=3).values() if not kids)
    assert sizes["r60"][0] >= leaves * 100  # the figure widens with the leaves (>=100 px per column)


def test_draw_trajectory(tmp_path: Path) -> None:
    world = build_world(load_maze(MAZE_1))
    cells = world.shortest_path_cells()
    centres = [world.cell_center(cell) for cell in cells]
    poses = [(2.0 * k, x, y) for k, (x, y) in enumerate(centres)]
    nodes = [("root", "", *centres[0]), ("M_n2", "E", *centres[1]), ("R_n4", "D", *centres[3]),
             ("L_n5", "O", *centres[5]), ("FINAL", "F", *centres[-1])]
    out = tmp_path / "trajectory.png"
    draw_trajectory(world=world, poses=poses, nodes=nodes, path=out, title="Maze_1 test")
    width, height = read_png(out)
    assert 700 < width < 1500 and 700 < height < 1500  # a square maze: a roughly square picture
    with pytest.raises(ValueError, match="'M_n2' has type 'X'"):
        draw_trajectory(world=world, poses=poses, nodes=[("M_n2", "X", 0.0, 0.0)], path=out)


def write_conf(path: Path, sections: dict[str, dict[str, str]]) -> None:
    parser = configparser.ConfigParser(interpolation=None)
    for name, tree in sections.items():
        parser[name] = {"maze_solved": "True", "tree_dict": json.dumps(tree)}
    with path.open("w", encoding="utf-8") as f:
        parser.write(f)


def test_mp_draw_conf_every_section_and_one(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    conf = tmp_path / "data_analysis.conf"
    write_conf(conf, {name: PUBLISHED[name]["tree_dict"] for name in ("Maze_1_SWEN_0", "Maze_1_NWES_0")})
    assert main([str(conf)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["Maze_1_NWES_0.png", "Maze_1_SWEN_0.png"]
    for png in tmp_path.glob("*.png"):
        read_png(png)
    assert main([str(conf), "--section", "Maze_1_NWES_0", "--out", str(tmp_path / "pics")]) == 0
    assert [p.name for p in (tmp_path / "pics").iterdir()] == ["Maze_1_NWES_0.png"]
    assert capsys.readouterr().out.splitlines()[-1] == str(tmp_path / "pics" / "Maze_1_NWES_0.png")


def test_mp_draw_run_json(tmp_path: Path) -> None:
    run = tmp_path / "run.json"
    run.write_text(json.dumps({"maze": "maze_1", "priority_list": ["SOUTH", "WEST", "EAST", "NORTH"],
                               "tree_dict": PUBLISHED["Maze_1_SWEN_0"]["tree_dict"]}), encoding="utf-8")
    assert main([str(run)]) == 0
    read_png(tmp_path / "tree.png")
    assert main([str(run), "--out", str(tmp_path / "x.png")]) == 0
    read_png(tmp_path / "x.png")


@pytest.mark.parametrize(
    ("setup", "args", "fault"),
    [
        (None, ["missing.conf"], "missing.conf: no such file"),
        ("conf", ["data_analysis.conf", "--section", "Maze_9_X_0"], "no section 'Maze_9_X_0'"),
        ("bad_tree", ["data_analysis.conf"], "Maze_1_BAD_0: tree_dict has no 'root' node"),
        ("not_ini", ["data_analysis.conf"], "not an INI file"),
        ("conf", ["data_analysis.conf", "--out", "one.png"], "is one file but 2 trees"),
        ("not_run", ["run.json"], "no 'tree_dict' key"),
    ],
)
def test_mp_draw_errors_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], setup: str | None, args: list[str], fault: str
) -> None:
    conf = tmp_path / "data_analysis.conf"
    if setup == "conf":
        write_conf(conf, {"Maze_1_SWEN_0": {}, "Maze_1_SWEN_1": {}})
    elif setup == "bad_tree":
        write_conf(conf, {"Maze_1_BAD_0": {"M_n2": {}}})
    elif setup == "not_ini":
        conf.write_text("tree_dict = {}\n", encoding="utf-8")
    elif setup == "not_run":
        (tmp_path / "run.json").write_text("[1, 2]", encoding="utf-8")
    argv = [str(tmp_path / a) if i == 0 or a.endswith(".png") else a for i, a in enumerate(args)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("mp-draw: ") and fault in err
    assert not list(tmp_path.glob("*.png"))
