"""run.json and data_analysis.conf: keys, names (never enum reprs), section naming, atomicity."""

from __future__ import annotations

import configparser
import json
import os
from pathlib import Path
from typing import Any

import msgspec
import pytest

from actors.agent.config import AppConfig, apply_overrides, load_config
from actors.agent.results import (
    DATA_ANALYSIS_KEYS,
    RUN_KEYS,
    RunRecord,
    append_data_analysis,
    build_failure_record,
    build_run_record,
    data_analysis_values,
    read_run_json,
    section_name,
    write_run_json,
)
from bridge.messages import RunResult

ROOT = Path(__file__).resolve().parents[2]
REFERENCE_FILE = ROOT.parent / "shared" / "reference" / "maze_1_published_runs.json"
REFERENCE = json.loads(REFERENCE_FILE.read_text()) if REFERENCE_FILE.exists() else {}
"""The published runs, when the shared folder is beside the tree (else a small made-up run)."""
EXPECTED_RUN_KEYS = (
    "solved failure maze body priority_list intelligence seed speed number_of_nodes "
    "number_of_dead_end tree_dict trajectory performed_com_actions sim_time_s wall_time_s "
    "distance_m shortest_path_m rotations balance_events collisions strategy cell_map realism "
    "search_time_s search_distance_m speed_run_time_s speed_run_distance_m "
    "maze_file maze_sha256 config software_version git_revision command_line"
).split()
EXPECTED_DATA_KEYS = (
    "maze_solved execution_time_sec speed rotation_speed safe_distance safe_side_distance "
    "max_rotations_attempts intelligence auto_balancing priority_list number_of_nodes "
    "number_of_dead_end tree_dict trajectory performed_commands performed_com_actions"
).split()

SMALL_TREE = {
    "root": {"M_n2": "(M , N , E)"},
    "M_n2": {"L_n3": "(L , W , D)", "R_n4": "(R , E , F)"},
    "L_n3": {},
    "FINAL": {},
}


def config(priority: str = "SWEN", intelligence: str = "low") -> AppConfig:
    return apply_overrides(load_config(ROOT / "config.conf"), priority=priority, intelligence=intelligence)


def run_result(name: str | None = None) -> RunResult:
    """The published run `name` as a controller result, or a small hand-made one."""
    if name and name in REFERENCE:
        ref = REFERENCE[name]
        tree, trajectory = ref["tree_dict"], ref["trajectory"]
        pairs = [tuple(pair) for pair in ref["performed_com_actions"]]
        nodes, dead = ref["number_of_nodes"], ref["number_of_dead_end"]
    else:
        tree, trajectory, nodes, dead = SMALL_TREE, ["NORTH", "EAST"], 4, 1
        pairs = [("START", None), ("RUN", "NORTH"), ("ROTATE", "EAST"), ("RUN", "EAST"), ("STOP", None)]
    return RunResult(
        solved=True,
        failure=None,
        t_s=536.7,
        number_of_nodes=nodes,
        number_of_dead_end=dead,
        tree_dict=tree,
        trajectory=trajectory,
        performed_com_actions=pairs,
        rotations=12,
        balance_events=0,
        cycles=4000,
    )


def record(cfg: AppConfig, result: RunResult, **overrides: Any) -> RunRecord:
    kwargs: dict[str, Any] = dict(
        result=result,
        config=cfg,
        maze_name="maze_1.txt",
        body="kinematic",
        wall_time_s=3.2,
        distance_m=41.5,
        shortest_path_m=12.0,
        collisions=0,
    )
    kwargs.update(overrides)
    return build_run_record(**kwargs)


def as_json(rec: RunRecord) -> dict[str, Any]:
    """What run.json holds for a record (its keys in order)."""
    fields: dict[str, Any] = json.loads(msgspec.json.encode(rec))
    return fields


# --- section names -----------------------------------------------------------------------


def test_section_name_uses_initials_and_the_first_free_index() -> None:
    swen = ["SOUTH", "WEST", "EAST", "NORTH"]

    def name(existing: list[str]) -> str:
        return section_name(maze_number=1, priority_list=swen, intelligence="low", existing_sections=existing)

    assert name([]) == "Maze_1_SWEN_0"
    assert name(["Maze_1_SWEN_0"]) == "Maze_1_SWEN_1"
    assert name(["Maze_1_SWEN_0", "Maze_1_SWEN_2"]) == "Maze_1_SWEN_1"
    assert name(["Maze_2_SWEN_0", "Maze_1_NWES_0"]) == "Maze_1_SWEN_0"


def test_without_a_maze_number_the_section_is_named_after_the_maze_file() -> None:
    news = ["NORTH", "EAST", "WEST", "SOUTH"]
    first = section_name(maze_number=None, priority_list=news, intelligence="low", existing_sections=[],
                         maze="loops_16x16_k20_s3.txt")
    again = section_name(maze_number=None, priority_list=news, intelligence="low", existing_sections=[first],
                         maze="loops_16x16_k20_s3.txt")
    assert (first, again) == ("loops_16x16_k20_s3_NEWS_0", "loops_16x16_k20_s3_NEWS_1")


def test_the_search_and_the_speed_run_are_scored_apart() -> None:
    rec = as_json(record(config(), run_result(), distance_m=30.0, speed_run_from=(100.0, 24.0)))
    assert (rec["search_time_s"], rec["search_distance_m"]) == (100.0, 24.0)
    assert rec["speed_run_time_s"] == pytest.approx(rec["sim_time_s"] - 100.0)
    assert rec["speed_run_distance_m"] == pytest.approx(6.0)
    whole = as_json(record(config(), run_result(), distance_m=30.0))
    assert (whole["search_time_s"], whole["search_distance_m"]) == (whole["sim_time_s"], 30.0)
    assert whole["speed_run_time_s"] is None and whole["speed_run_distance_m"] is None


def test_section_name_is_random_for_mid_and_initials_for_high() -> None:
    nwes = ["NORTH", "WEST", "EAST", "SOUTH"]
    mid = section_name(maze_number=3, priority_list=nwes, intelligence="mid", existing_sections=["Maze_3_RANDOM_0"])
    high = section_name(maze_number=3, priority_list=nwes, intelligence="high", existing_sections=[])
    assert (mid, high) == ("Maze_3_RANDOM_1", "Maze_3_NWES_0")


# --- run.json ----------------------------------------------------------------------------


def test_run_keys_are_exactly_the_issue_list() -> None:
    assert list(RUN_KEYS) == EXPECTED_RUN_KEYS
    assert list(DATA_ANALYSIS_KEYS) == EXPECTED_DATA_KEYS


def test_run_record_carries_the_result_and_config_by_name() -> None:
    cfg = config("SWEN")
    rec = as_json(record(cfg, run_result("Maze_1_SWEN_0")))
    assert list(rec) == EXPECTED_RUN_KEYS
    assert rec["solved"] is True and rec["failure"] is None
    assert rec["priority_list"] == ["SOUTH", "WEST", "EAST", "NORTH"]
    assert (rec["intelligence"], rec["seed"], rec["speed"]) == ("low", 0, 8.0)
    assert (rec["maze"], rec["body"], rec["collisions"], rec["rotations"]) == ("maze_1.txt", "kinematic", 0, 12)
    assert rec["performed_com_actions"][0] == ["START", None]
    if REFERENCE:
        ref = REFERENCE["Maze_1_SWEN_0"]
        for key in ("tree_dict", "trajectory", "performed_com_actions", "number_of_nodes", "number_of_dead_end"):
            assert rec[key] == ref[key]


def test_failure_override_marks_the_run_failed() -> None:
    rec = as_json(record(config(), run_result(), failure_override="agent aborted: time budget"))
    assert rec["solved"] is False and rec["failure"] == "agent aborted: time budget"
    assert rec["tree_dict"] == SMALL_TREE  # what the controller explored is kept


def test_non_finite_metrics_become_null() -> None:
    rec = as_json(record(config(), run_result(), shortest_path_m=float("inf"), distance_m=float("nan")))
    assert rec["shortest_path_m"] is None and rec["distance_m"] is None


def test_failure_record_has_the_same_keys_and_an_empty_tree() -> None:
    rec = as_json(build_failure_record(
        reason="body died (liveliness lost)",
        config=config(),
        maze_name="maze_1.txt",
        body="pybullet",
        sim_time_s=12.5,
        wall_time_s=1.5,
        distance_m=2.0,
        shortest_path_m=12.0,
        collisions=1,
    ))
    assert list(rec) == EXPECTED_RUN_KEYS
    assert rec["solved"] is False and rec["failure"] == "body died (liveliness lost)"
    assert rec["tree_dict"] == {} and rec["trajectory"] == [] and rec["performed_com_actions"] == []
    assert (rec["number_of_nodes"], rec["number_of_dead_end"], rec["sim_time_s"]) == (0, 0, 12.5)


def test_run_json_round_trips(tmp_path: Path) -> None:
    rec = record(config(), run_result("Maze_1_SWEN_0"))
    path = tmp_path / "out" / "run.json"
    write_run_json(path, rec)
    assert json.loads(path.read_text()) == as_json(rec)
    assert read_run_json(path) == rec
    assert os.listdir(path.parent) == ["run.json"]  # no temporary left behind


def test_run_json_is_indented_json_in_key_order(tmp_path: Path) -> None:
    """The file's bytes: two-space indented JSON of the keys in order, names and nulls as such."""
    rec = record(config(), run_result(), distance_m=float("nan"))
    path = tmp_path / "run.json"
    write_run_json(path, rec)
    expected = {key: getattr(rec, key) for key in EXPECTED_RUN_KEYS}
    expected["performed_com_actions"] = [list(pair) for pair in rec.performed_com_actions]
    assert path.read_text() == json.dumps(expected, indent=2) + "\n"
    assert '"distance_m": null' in path.read_text() and '[\n      "START",\n      null\n    ]' in path.read_text()


@pytest.mark.parametrize(("text", "says"), [
    ("[1, 2]", "Expected `object`, got `array`"),
    ('{"solved": true}', "missing required field"),
    ("{", "truncated"),
])
def test_a_file_that_is_not_a_run_record_is_a_one_line_error(tmp_path: Path, text: str, says: str) -> None:
    path = tmp_path / "run.json"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        read_run_json(path)
    message = str(info.value)
    assert message.startswith(f"{path}: not a run record: ") and says in message and "\n" not in message


def test_a_failed_write_keeps_the_old_file_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "run.json"
    write_run_json(path, record(config(), run_result(), failure_override="stuck"))
    before = path.read_bytes()

    def crash(src: str, dst: str) -> None:
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        write_run_json(path, record(config(), run_result()))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.json"]


# --- data_analysis.conf ------------------------------------------------------------------


def test_two_runs_append_two_sections_that_read_back(tmp_path: Path) -> None:
    path = tmp_path / "data_analysis.conf"
    swen, nwes = config("SWEN"), config("NWES")
    rec_swen = record(swen, run_result("Maze_1_SWEN_0"))
    rec_nwes = record(nwes, run_result("Maze_1_NWES_0"), failure_override="stuck")
    first = append_data_analysis(path, maze_number=1, section_values=data_analysis_values(record=rec_swen, config=swen))
    second = append_data_analysis(path, maze_number=1, section_values=data_analysis_values(record=rec_nwes, config=nwes))
    third = append_data_analysis(path, maze_number=1, section_values=data_analysis_values(record=rec_swen, config=swen))
    assert (first, second, third) == ("Maze_1_SWEN_0", "Maze_1_NWES_0", "Maze_1_SWEN_1")

    parser = configparser.ConfigParser(interpolation=None)
    parser.read(path, encoding="utf-8")
    assert parser.sections() == [first, second, third]
    for name, rec in ((first, as_json(rec_swen)), (second, as_json(rec_nwes))):
        section = parser[name]
        assert list(section) == EXPECTED_DATA_KEYS
        assert section.getboolean("maze_solved") is rec["solved"]
        assert section.getfloat("execution_time_sec") == rec["sim_time_s"]
        assert section.getfloat("speed") == 8.0 and section.getfloat("rotation_speed") == 2.0
        assert section.getfloat("safe_distance") == 0.2 and section.getfloat("safe_side_distance") == 0.12
        assert section.getint("max_rotations_attempts") == 20
        assert section["intelligence"] == "low" and section["auto_balancing"] == "on"
        assert section["priority_list"] == ", ".join(rec["priority_list"])
        assert section.getint("number_of_nodes") == rec["number_of_nodes"]
        assert section.getint("number_of_dead_end") == rec["number_of_dead_end"]
        assert json.loads(section["tree_dict"]) == rec["tree_dict"]
        assert section["trajectory"].split(", ") == rec["trajectory"]
        assert json.loads(section["performed_com_actions"]) == rec["performed_com_actions"]
    assert parser[first]["priority_list"] == "SOUTH, WEST, EAST, NORTH"
    commands = parser[first]["performed_commands"].split(", ")
    assert commands[0] == "START" and "ROTATE" in commands
    assert set(commands) == {command for command, _ in rec_swen.performed_com_actions}
    assert all(a != b for a, b in zip(commands, commands[1:]))  # consecutive duplicates dropped


def test_mid_runs_are_named_random(tmp_path: Path) -> None:
    cfg = config("NWES", intelligence="mid")
    values = data_analysis_values(record=record(cfg, run_result()), config=cfg)
    path = tmp_path / "data_analysis.conf"
    assert append_data_analysis(path, maze_number=1, section_values=values) == "Maze_1_RANDOM_0"
    assert append_data_analysis(path, maze_number=1, section_values=values) == "Maze_1_RANDOM_1"


def test_existing_content_is_kept_byte_for_byte(tmp_path: Path) -> None:
    path = tmp_path / "data_analysis.conf"
    old = "# runs of the original\n[Maze_1_SWEN_0]\nmaze_solved = True\n"
    path.write_text(old, encoding="utf-8")
    cfg = config("SWEN")
    name = append_data_analysis(
        path, maze_number=1, section_values=data_analysis_values(record=record(cfg, run_result()), config=cfg)
    )
    assert name == "Maze_1_SWEN_1"
    assert path.read_text(encoding="utf-8").startswith(old + "\n[Maze_1_SWEN_1]\n")


def test_an_unreadable_results_file_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "data_analysis.conf"
    path.write_text("not an ini file\n", encoding="utf-8")
    cfg = config()
    with pytest.raises(ValueError) as info:
        append_data_analysis(
            path, maze_number=1, section_values=data_analysis_values(record=record(cfg, run_result()), config=cfg)
        )
    assert str(info.value).startswith(f"{path}: not an INI file") and "\n" not in str(info.value)
    assert path.read_text(encoding="utf-8") == "not an ini file\n"


def test_no_enum_reprs_in_written_files(tmp_path: Path) -> None:
    cfg = config("SWEN")
    rec = record(cfg, run_result("Maze_1_SWEN_0"))
    write_run_json(tmp_path / "run.json", rec)
    append_data_analysis(
        tmp_path / "data_analysis.conf", maze_number=1, section_values=data_analysis_values(record=rec, config=cfg)
    )
    for name in ("run.json", "data_analysis.conf"):
        text = (tmp_path / name).read_text(encoding="utf-8")
        for repr_start in ("<Compass.", "<Command.", "Compass.", "Command.", "<NodeType."):
            assert repr_start not in text, name
        assert "NORTH" in text and "ROTATE" in text


def test_run_json_records_the_realism_profile_beside_the_seed() -> None:
    cfg = apply_overrides(config(), realism="car,-latency", seed="7")
    fields = as_json(record(cfg, run_result()))
    assert (fields["realism"], fields["seed"]) == ("car,-latency", 7)
    assert as_json(record(config(), run_result()))["realism"] == "ideal"
