"""The pictures of a run (SPEC §6): the exploration tree (the report's DrawTree) and the trajectory.

The tree is laid out top-down in pure Python (leaves evenly spaced in L, M, R order, each parent
centred over its children), so nothing beyond networkx and matplotlib is needed; the original
needed Graphviz. Figures are built on ``matplotlib.figure.Figure`` (Agg), never pyplot, so
drawing is headless and leaves no global state behind.

    mp-draw results/run.json                       # -> results/tree.png
    mp-draw data_analysis.conf [--section NAME] [--out DIR]   # -> <section>.png each

A missing file, an unknown section or a malformed tree prints one line on stderr and exits 2.
"""

from __future__ import annotations

import argparse
import configparser
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from actors.controller.tree import parse_edges
from world.geometry import World
from bridge.prologue import refuse

ROOT = "root"
TYPE_NAMES: dict[str, str] = {
    ROOT: "root", "E": "EXPLORED", "O": "OBSERVED", "D": "DEAD_END", "F": "FINAL",
}
"""Node types in legend order: the root, then the type letters of the tree_dict labels."""
_COLOURS = {ROOT: "#1b5e20", "E": "#66bb6a", "O": "#fdd835", "D": "#e53935", "F": "#1e88e5"}
_TEXT_COLOURS = {ROOT: "white", "E": "black", "O": "black", "D": "white", "F": "white"}
_SLOT_ORDER = {"L": 0, "M": 1, "R": 2}

_X_IN, _Y_IN = 1.05, 0.72
"""Inches per leaf column and per tree level: the tree figure grows with width and depth."""
_NODE_PT = 30.0
"""Node circle diameter in points; names (5 characters at 7 pt) fit inside."""
_RADIUS_PT = _NODE_PT / 2
_HEAD_LENGTH_PT, _HEAD_HALF_WIDTH_PT = 3.6, 1.8
"""An edge's arrow head, as matplotlib's ``-|>`` at a mutation scale of 9."""
_EDGE_COLOUR = "#616161"
_MAX_PX = 30000
"""Largest side of a PNG; the dpi drops for huge trees rather than hitting Agg's limit."""
_MAX_PIXELS = 40e6
"""Largest PNG area (160 MB of RGBA while drawing): a tree's figure grows with its width times
its depth, so without this cap a 32x32 maze's tree takes seconds and gigabytes per drawing."""


class TreeError(ValueError):
    """A tree_dict that is not the report's format; the message is one line naming the fault."""


def node_colour(node_type: str) -> str:
    """Fill colour of a node type: ``root`` dark green, E green, O yellow, D red, F blue."""
    try:
        return _COLOURS[node_type]
    except KeyError:
        raise ValueError(f"node type {node_type!r} is not one of {', '.join(TYPE_NAMES)}") from None


def tree_graph(tree_dict: Mapping[str, Mapping[str, str]]) -> nx.DiGraph[str]:
    """The tree as a DiGraph: node attribute ``type`` (root/O/E/D/F), edge attributes ``label``, ``slot``.

    An empty dict is a tree with the root alone (a run that failed before its first decision).
    A child that has no key of its own is a leaf. Raises TreeError on anything else that is not
    a tree rooted at ``root`` with well-formed ``(slot , compass , type)`` labels.
    """
    try:
        edges = parse_edges(tree_dict)
    except ValueError as exc:
        raise TreeError(str(exc)) from None
    graph: nx.DiGraph[str] = nx.DiGraph()
    graph.add_node(ROOT, type=ROOT)
    if edges and ROOT not in edges:
        raise TreeError("tree_dict has no 'root' node")
    for parent, children in edges.items():
        graph.add_node(parent)
        slots: set[str] = set()
        for child, edge in children.items():
            slot = edge.slot.value
            if child == ROOT or child in graph and graph.in_degree(child):
                raise TreeError(f"node {child!r} has more than one parent")
            if slot in slots:
                raise TreeError(f"node {parent!r} has two children in slot {slot}")
            slots.add(slot)
            graph.add_edge(parent, child, label=edge.label, slot=slot)
            graph.nodes[child]["type"] = edge.type.value
    unreachable = set(graph) - nx.descendants(graph, ROOT) - {ROOT}
    if unreachable:
        raise TreeError(f"node {sorted(unreachable)[0]!r} is not reachable from root")
    return graph


def tree_layout(graph: nx.DiGraph[str]) -> dict[str, tuple[float, float]]:
    """Top-down tidy positions: x in leaf columns (0, 1, ...), y = -depth; root at y = 0.

    Leaves take consecutive columns in depth-first L, M, R order, so every subtree owns a
    contiguous range of columns and nodes of one level never overlap; each parent sits
    midway between its first and last child. Iterative, so deep chains cannot overflow.
    """
    order: list[str] = []
    depth = {ROOT: 0}
    stack = [ROOT]
    while stack:
        node = stack.pop()
        order.append(node)
        kids = _children(graph, node)
        for kid in kids:
            depth[kid] = depth[node] + 1
        stack.extend(reversed(kids))
    x: dict[str, float] = {}
    column = 0
    for node in order:
        if not graph.out_degree(node):
            x[node] = float(column)
            column += 1
    for node in reversed(order):
        kids = _children(graph, node)
        if kids:
            x[node] = (x[kids[0]] + x[kids[-1]]) / 2.0
    return {node: (x[node], -float(depth[node])) for node in order}


def draw_tree(tree_dict: Mapping[str, Mapping[str, str]], path: Path, *, title: str = "") -> None:
    """Draw the tree to a PNG: coloured nodes with their names, edges labelled with the triple."""
    graph = tree_graph(tree_dict)
    pos = tree_layout(graph)
    columns = max(x for x, _ in pos.values()) + 1
    levels = -min(y for _, y in pos.values()) + 1
    top_in, bottom_in, side_in = 1.15, 0.2, 0.35
    width_in = max(8.0, columns * _X_IN + 2 * side_in)
    height_in = levels * _Y_IN + top_in + bottom_in
    fig = Figure(figsize=(width_in, height_in))
    ax = fig.add_axes((0.0, bottom_in / height_in, 1.0, 1.0 - (top_in + bottom_in) / height_in))
    half_span = width_in / _X_IN / 2
    centre = (columns - 1) / 2
    ax.set_xlim(centre - half_span, centre + half_span)
    ax.set_ylim(-levels + 0.5, 0.5)
    ax.set_axis_off()

    node_size = _NODE_PT**2
    _draw_edges(ax, graph, pos, pt_per_unit=(_X_IN * 72.0, _Y_IN * 72.0))
    types = nx.get_node_attributes(graph, "type")
    counts = {t: 0 for t in TYPE_NAMES}
    for node_type in types.values():
        counts[node_type] += 1
    for node_type in TYPE_NAMES:
        nodes = [n for n in graph if types[n] == node_type]
        if not nodes:
            continue
        xy = np.array([pos[n] for n in nodes])
        ax.scatter(xy[:, 0], xy[:, 1], s=node_size, c=_COLOURS[node_type], edgecolors="#212121",
                   linewidths=0.8, zorder=3)
        for n in nodes:
            ax.text(*pos[n], n, ha="center", va="center", fontsize=6.5 if len(n) > 5 else 7,
                    color=_TEXT_COLOURS[node_type], zorder=4, fontweight="bold")

    handles = [_legend_dot(t, f"{TYPE_NAMES[t]} ({counts[t]})") for t in TYPE_NAMES]
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 1.0 - 0.55 / height_in),
               ncol=len(handles), fontsize=8, frameon=False, handlelength=1.2, columnspacing=1.2)
    dead_ends = counts["D"]
    heading = f"{title}  —  " if title else ""
    fig.suptitle(f"{heading}{graph.number_of_nodes()} nodes, {dead_ends} dead ends",
                 y=1.0 - 0.12 / height_in, va="top", fontsize=11, fontweight="bold")
    _save(fig, Path(path))


def _draw_edges(ax: Any, graph: nx.DiGraph[str], pos: Mapping[str, tuple[float, float]], *,
                pt_per_unit: tuple[float, float]) -> None:
    """Each edge as an arrow from circle to circle with its label on a white box: one line
    collection and one polygon collection for all the arrows, laid out in points from the
    axes' fixed scale (per-edge arrow patches clip their paths against the circles at every
    draw, which cost most of a drawing)."""
    sx, sy = pt_per_unit
    shafts: list[tuple[tuple[float, float], tuple[float, float]]] = []
    heads: list[list[tuple[float, float]]] = []
    for parent, child in graph.edges:
        (x0, y0), (x1, y1) = pos[parent], pos[child]
        dx, dy = (x1 - x0) * sx, (y1 - y0) * sy
        length = math.hypot(dx, dy)
        ux, uy = dx / length, dy / length
        start = (x0 + ux * _RADIUS_PT / sx, y0 + uy * _RADIUS_PT / sy)
        tip = (x1 - ux * _RADIUS_PT / sx, y1 - uy * _RADIUS_PT / sy)
        bx, by = tip[0] - ux * _HEAD_LENGTH_PT / sx, tip[1] - uy * _HEAD_LENGTH_PT / sy
        wx, wy = -uy * _HEAD_HALF_WIDTH_PT / sx, ux * _HEAD_HALF_WIDTH_PT / sy
        shafts.append((start, (bx, by)))
        heads.append([tip, (bx + wx, by + wy), (bx - wx, by - wy)])
        at = 0.58 if graph.out_degree(parent) > 1 else 0.5  # siblings' labels sit nearer the parent, where edges part
        ax.text(at * start[0] + (1 - at) * tip[0], at * start[1] + (1 - at) * tip[1], graph.edges[parent, child]["label"],
                ha="center", va="center", fontsize=6.5, color="#263238", zorder=2,
                bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.9})
    ax.add_collection(LineCollection(shafts, colors=_EDGE_COLOUR, linewidths=1.0, zorder=1))
    ax.add_collection(PolyCollection(heads, facecolors=_EDGE_COLOUR, edgecolors=_EDGE_COLOUR, linewidths=1.0,
                                     zorder=1))


def draw_trajectory(
    *,
    world: World,
    poses: list[tuple[float, float, float]],
    nodes: list[tuple[str, str, float, float]],
    path: Path,
    title: str = "",
    cell_map: Mapping[str, Any] | None = None,
) -> None:
    """Draw the maze from above with the robot's path coloured by time and the tree's nodes.

    poses are (t_s, x_m, y_m); nodes are (name, type letter O/E/D/F, x_m, y_m), the node named
    ``root`` drawn as the root whatever its letter. cell_map (a CellMap.to_dict export) adds
    what the robot sensed: its visited cells shaded, the walls it saw as orange lines.
    """
    marks = [(name, ROOT if name == ROOT else kind, x, y) for name, kind, x, y in nodes]
    for name, kind, _, _ in marks:
        if kind not in _COLOURS:
            raise ValueError(f"node {name!r} has type {kind!r}, not one of O, E, D, F")
    extent_x = world.maze.width * world.pitch_m + world.wall_m
    extent_y = world.maze.height * world.pitch_m + world.wall_m
    scale = 7.5 / max(extent_x, extent_y)
    fig = Figure(figsize=(extent_x * scale + 2.4, extent_y * scale + 1.6))
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    margin = world.pitch_m * 0.4
    ax.set_xlim(-margin, extent_x + margin)
    ax.set_ylim(-margin, extent_y + margin)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or world.maze.name, fontweight="bold")

    walls = [Rectangle((x0, y0), x1 - x0, y1 - y0) for x0, y0, x1, y1 in world.wall_boxes]
    ax.add_collection(PatchCollection(walls, facecolor="#455a64", edgecolor="none", zorder=1))
    gx0, gy0, gx1, gy1 = world.gate_box
    ax.add_patch(Rectangle((gx0, gy0), gx1 - gx0, gy1 - gy0, facecolor="#00e676", edgecolor="#1b5e20",
                           hatch="///", linewidth=1.5, zorder=2))
    if cell_map is not None:
        _draw_cell_map(ax, cell_map, pitch=world.pitch_m, wall=world.wall_m)

    track = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(track) >= 2:
        segments = np.stack([track[:-1, 1:], track[1:, 1:]], axis=1)
        line = LineCollection(list(segments), cmap="plasma", linewidths=2.2, zorder=3, capstyle="round")
        line.set_array((track[:-1, 0] + track[1:, 0]) / 2.0)
        ax.add_collection(line)
        fig.colorbar(line, ax=ax, label="robot time (s)", shrink=0.8, pad=0.02)

    sx, sy, yaw = world.start_pose
    ax.scatter([sx], [sy], marker=(3, 0, np.degrees(yaw) - 90.0), s=260, c="white", edgecolors="#1b5e20",
               linewidths=2.0, zorder=5)
    for name, kind, x, y in marks:
        ax.scatter([x], [y], s=55, c=_COLOURS[kind], edgecolors="#212121", linewidths=0.8, zorder=6)
        ax.annotate(name, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=6.5, zorder=7,
                    bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75})

    present = [t for t in TYPE_NAMES if any(kind == t for _, kind, _, _ in marks)]
    handles = [
        Line2D([], [], marker=(3, 0, 0), linestyle="none", markersize=11, markerfacecolor="white",
               markeredgecolor="#1b5e20", markeredgewidth=2.0, label="start"),
        Patch(facecolor="#00e676", edgecolor="#1b5e20", hatch="///", label="exit gate"),
        *(_legend_dot(t, TYPE_NAMES[t], marker=True) for t in present),
        *([Patch(facecolor=_VISITED, label="visited cell"), Line2D([], [], color=_SENSED, linewidth=2.5,
                                                                    label="sensed wall")] if cell_map else []),
    ]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=len(handles),
              fontsize=8, frameon=False, handlelength=1.4, columnspacing=1.0)
    _save(fig, Path(path))


_VISITED = "#bbdefb"
_SENSED = "#ff6d00"


def _draw_cell_map(ax: Any, cell_map: Mapping[str, Any], *, pitch: float, wall: float) -> None:
    """Visited cells as light squares, sensed walls as lines along the wall's centre, post to post."""
    squares = [Rectangle((c * pitch + wall, r * pitch + wall), pitch - wall, pitch - wall)
               for c, r in cell_map["visited"]]
    ax.add_collection(PatchCollection(squares, facecolor=_VISITED, edgecolor="none", zorder=1.5))
    mid = wall / 2.0
    segments = [((c * pitch + wall, (r + 1) * pitch + mid), ((c + 1) * pitch, (r + 1) * pitch + mid)) if side == "N"
                else (((c + 1) * pitch + mid, r * pitch + wall), ((c + 1) * pitch + mid, (r + 1) * pitch))
                for c, r, side in cell_map["walls"]]
    ax.add_collection(LineCollection(segments, colors=_SENSED, linewidths=2.5, zorder=2.5))


def main(argv: list[str] | None = None) -> int:
    """``mp-draw``: draw the tree of a run.json, or of data_analysis.conf sections; returns the exit status."""
    parser = argparse.ArgumentParser(prog="mp-draw", description="Draw exploration trees to PNG (SPEC §6).")
    parser.add_argument("file", type=Path, help="a run.json or a data_analysis.conf")
    parser.add_argument("--section", help="the data_analysis.conf section to draw (default: every section)")
    parser.add_argument("--out", type=Path, help="PNG file (one tree) or folder (default: next to FILE)")
    args = parser.parse_args(argv)
    try:
        trees = load_trees(args.file)
        if args.section is not None:
            if args.section not in trees:
                raise ValueError(f"{args.file}: no section {args.section!r} (has: {', '.join(trees) or 'none'})")
            trees = {args.section: trees[args.section]}
        if args.out is not None and args.out.suffix.lower() == ".png" and len(trees) != 1:
            raise ValueError(f"--out {args.out} is one file but {len(trees)} trees are selected; give a folder")
        for name, (title, tree) in trees.items():
            if args.out is not None and args.out.suffix.lower() == ".png":
                target = args.out
            else:
                target = (args.out or args.file.parent) / f"{name}.png"
            try:
                draw_tree(tree, target, title=title)
            except TreeError as exc:
                raise ValueError(f"{args.file}: {name}: {exc}") from None
            print(target)
    except (ValueError, OSError) as exc:
        return refuse(_one_line(exc), prog="mp-draw")
    return 0


def load_trees(path: Path) -> dict[str, tuple[str, Any]]:
    """{output name: (title, tree_dict)} of a file: a run.json (one tree, named ``tree``), a
    data_analysis.conf (one per section, tree_dict as JSON) or a JSON of such sections (the
    published reference runs). The tree_dicts are not validated here; draw_tree does that.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read: {_one_line(exc)}") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not JSON: {exc}") from None
        if isinstance(data, dict) and "tree_dict" in data:
            initials = "".join(str(p)[:1] for p in data.get("priority_list", []))
            return {"tree": (f"{data.get('maze', path.stem)} {initials}".strip(), data["tree_dict"])}
        if isinstance(data, dict) and data and all(isinstance(v, dict) and "tree_dict" in v for v in data.values()):
            return {name: (name, run["tree_dict"]) for name, run in data.items()}
        raise ValueError(f"{path}: no 'tree_dict' key (not a run.json)")
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read_string(text, source=str(path))
    except configparser.Error as exc:
        raise ValueError(f"{path}: not an INI file: {_one_line(exc)}") from None
    trees: dict[str, tuple[str, Any]] = {}
    for name in parser.sections():
        raw = parser[name].get("tree_dict")
        if raw is None:
            raise ValueError(f"{path}: [{name}] has no tree_dict")
        try:
            trees[name] = (name, json.loads(raw))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: [{name}] tree_dict is not JSON: {exc}") from None
    if not trees:
        raise ValueError(f"{path}: no sections (not a data_analysis.conf)")
    return trees


def _children(graph: nx.DiGraph[str], node: str) -> list[str]:
    """A node's children in L, M, R order."""
    return sorted(graph.successors(node), key=lambda kid: _SLOT_ORDER[graph.edges[node, kid]["slot"]])


def _legend_dot(node_type: str, label: str, *, marker: bool = False) -> Line2D:
    return Line2D([], [], marker="o", linestyle="none", markersize=8 if marker else 11, label=label,
                  markerfacecolor=_COLOURS[node_type], markeredgecolor="#212121", markeredgewidth=0.8)


def _save(fig: Figure, path: Path) -> None:
    """The PNG, cropped to what is drawn. The crop is measured on a renderer without drawing:
    ``bbox_inches="tight"`` would draw the whole figure once more to find it, for the same box."""
    path.parent.mkdir(parents=True, exist_ok=True)
    width_in, height_in = fig.get_size_inches()
    dpi = min(110.0, _MAX_PX / max(width_in, height_in), (_MAX_PIXELS / (width_in * height_in)) ** 0.5)
    fig.set_dpi(dpi)
    crop = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer()).padded(0.15)  # type: ignore[no-untyped-call]  # matplotlib leaves it unannotated
    fig.savefig(path, dpi=dpi, facecolor="white", bbox_inches=crop)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
