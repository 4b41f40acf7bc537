"""The agent's store of solved runs: maze hash, route derivation, round trip, and the two
questions intelligence high asks (best route of a known maze, best priority for a new one)."""

from __future__ import annotations

import hashlib
import json
import threading
from pathlib import Path
from typing import Any

import msgspec
import pytest

from actors.agent.results import RunRecord
from actors.agent.store import RunStore, StoredRun, StoreError, final_route, maze_hash

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "maze_1_published_runs.json"
MAZE_1_ROUTE = ("NORTH WEST NORTH WEST SOUTH WEST NORTH EAST NORTH EAST NORTH WEST SOUTH WEST SOUTH "
                "WEST SOUTH WEST NORTH EAST NORTH WEST NORTH EAST NORTH WEST NORTH").split()


@pytest.fixture(scope="module")
def published() -> dict[str, Any]:
    runs: dict[str, Any] = json.loads(REFERENCE.read_text())
    return runs


def _run(*, maze_hash: str = "h1", priority: str = "NWES", time_s: float = 100.0, cells: int = 64,
         distance_m: float | None = 20.0, intelligence: str = "low", guided: bool = False,
         route: list[str] | None = None) -> StoredRun:
    names = {"N": "NORTH", "S": "SOUTH", "E": "EAST", "W": "WEST"}
    return StoredRun(maze_hash=maze_hash, maze="m.txt", cells=cells,
                     priority_list=[names[c] for c in priority], intelligence=intelligence,
                     guided=guided, sim_time_s=time_s, distance_m=distance_m, number_of_dead_end=0,
                     route=route or ["NORTH"])


def test_the_route_of_both_published_trees_is_the_final_branch(published: dict[str, Any]) -> None:
    for ref in published.values():
        assert final_route(ref["tree_dict"]) == MAZE_1_ROUTE


def test_route_of_a_tree_without_final_is_refused_and_of_a_final_root_is_empty() -> None:
    with pytest.raises(ValueError, match="^tree_dict has no FINAL node"):
        final_route({"root": {"M_n2": "(M , N , D)"}, "M_n2": {}})
    assert final_route({"FINAL": {}}) == []


def test_maze_hash_is_the_sha256_of_the_content(tmp_path: Path) -> None:
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("o---o\n|   |\n")
    b.write_text("o---o\n|   |\n")
    assert maze_hash(a) == maze_hash(b) == hashlib.sha256(a.read_bytes()).hexdigest()
    b.write_text("o---o\n| S |\n")
    assert maze_hash(a) != maze_hash(b)


def test_round_trip_one_json_line_per_run(tmp_path: Path, published: dict[str, Any]) -> None:
    store = RunStore(path=tmp_path / "deep" / "store.jsonl")
    assert store.runs() == [] and store.best_route("h1") is None and store.best_priority() is None
    ref = published["Maze_1_SWEN_0"]
    record = RunRecord(solved=True, failure=None, maze="maze_1.txt", body="kinematic", priority_list=ref["priority_list"],
                       intelligence="low", seed=0, speed=8.0, number_of_nodes=ref["number_of_nodes"],
                       number_of_dead_end=8, tree_dict=ref["tree_dict"], trajectory=ref["trajectory"],
                       performed_com_actions=[], sim_time_s=231.05, wall_time_s=3.0, distance_m=40.95,
                       shortest_path_m=21.94, rotations=39, balance_events=0, collisions=0, strategy="tree",
                       cell_map=None)
    first = StoredRun.from_record(record, maze_hash="h1", cells=64, guided=False)
    assert first.route == MAZE_1_ROUTE
    second = _run(maze_hash="h2")
    store.append(first)
    store.append(second)
    assert store.runs() == [first, second]
    lines = store.path.read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["maze_hash"] == "h1"
    with pytest.raises(ValueError, match="is not solved"):
        StoredRun.from_record(msgspec.structs.replace(record, solved=False), maze_hash="h1", cells=64, guided=False)
    with pytest.raises(ValueError, match="has no robot time"):
        StoredRun.from_record(msgspec.structs.replace(record, sim_time_s=None), maze_hash="h1", cells=64, guided=False)


def test_concurrent_appends_never_interleave(tmp_path: Path) -> None:
    store = RunStore(path=tmp_path / "store.jsonl")
    long_route = ["NORTH", "WEST"] * 500  # lines of about 8 kB

    def append_25(k: int) -> None:
        for _ in range(25):
            store.append(_run(maze_hash=f"t{k}", route=long_route))

    threads = [threading.Thread(target=append_25, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    runs = store.runs()
    assert len(runs) == 100 and all(r.route == long_route for r in runs)


def test_a_broken_line_is_reported_with_the_file_and_line(tmp_path: Path) -> None:
    store = RunStore(path=tmp_path / "store.jsonl")
    store.append(_run())
    with store.path.open("a") as f:
        f.write('{"maze_hash": "h1", "maze": \n')
    with pytest.raises(StoreError, match=r"store.jsonl line 2: ") as info:
        store.runs()
    assert "\n" not in str(info.value)


def test_best_route_is_the_shortest_distance_run_of_that_maze(tmp_path: Path) -> None:
    store = RunStore(path=tmp_path / "store.jsonl")
    store.append(_run(distance_m=30.0, route=["NORTH", "WEST"]))
    store.append(_run(distance_m=22.0, route=["NORTH", "EAST"]))
    store.append(_run(distance_m=None, time_s=1.0, route=["WEST"]))  # unknown distance comes last
    store.append(_run(maze_hash="other", distance_m=1.0, route=["SOUTH"]))
    assert store.best_route("h1") == ["NORTH", "EAST"]
    assert store.best_route("other") == ["SOUTH"]
    assert store.best_route("never") is None


def test_best_priority_is_the_most_common_among_the_fastest_quarter_per_cell(tmp_path: Path) -> None:
    store = RunStore(path=tmp_path / "store.jsonl")
    # 12 eligible runs: the fastest quarter (3) by time per cell are two SWEN and one NWES
    for priority, time_s, cells in [("SWEN", 100, 100), ("NWES", 30, 36), ("SWEN", 95, 100),
                                    ("ENWS", 90, 36), ("ENWS", 200, 100), ("ENWS", 80, 36)]:
        store.append(_run(priority=priority, time_s=time_s, cells=cells))
    for k in range(6):
        store.append(_run(priority="WNSE", time_s=500 + k, cells=36))
    # never counted: a guided run and a mid run, however fast
    store.append(_run(priority="ESWN", time_s=1, guided=True, intelligence="high"))
    store.append(_run(priority="ESWN", time_s=1, intelligence="mid"))
    assert store.best_priority() == ["SOUTH", "WEST", "EAST", "NORTH"]
    # of 8, the fastest 2 are one NWES and one ENWS: the tie goes to the faster; high that
    # explored (no route) counts
    tie = RunStore(path=tmp_path / "tie.jsonl")
    for priority, time_s in [("ENWS", 50), ("NWES", 10), ("ENWS", 600), ("NWES", 400),
                             ("WNSE", 900), ("WNSE", 901), ("WNSE", 902), ("WNSE", 903)]:
        tie.append(_run(priority=priority, time_s=time_s, intelligence="high"))
    assert tie.best_priority() == ["NORTH", "WEST", "EAST", "SOUTH"]
