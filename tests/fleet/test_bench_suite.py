"""mp-bench: a small suite run two at a time, each run its own launch with its own robot name
and hub; one CSV/JSON row per run, the summary table and the plot."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from bench.suite import COLUMNS, main, summarize


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    out = tmp_path_factory.mktemp("bench")
    status = main(["--no-shipped", "--sizes", "4x4", "5x5", "--count", "1", "--priorities", "SWEN", "NWES",
                   "--jobs", "2", "--out", str(out)])
    return out, status


def test_one_row_per_run_in_csv_and_json(suite: tuple[Path, int]) -> None:
    out, status = suite
    assert status == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(COLUMNS)
    assert sorted((r["maze"], r["priority"]) for r in rows) == [
        ("gen_4x4_s1", "NWES"), ("gen_4x4_s1", "SWEN"), ("gen_5x5_s1", "NWES"), ("gen_5x5_s1", "SWEN")]
    records = json.loads((out / "results.json").read_text())
    assert [r["run"] for r in records] == [r["run"] for r in rows]
    for record in records:
        run = json.loads((out / "runs" / record["run"] / "run.json").read_text())
        assert record["solved"] is True and record["exit_status"] == 0 and record["collisions"] == 0
        assert record["nodes"] == run["number_of_nodes"] and record["robot_time_s"] == run["sim_time_s"]
        assert record["distance_ratio"] == pytest.approx(run["distance_m"] / run["shortest_path_m"], rel=1e-3)
        assert record["real_time_factor"] == pytest.approx(run["sim_time_s"] / run["wall_time_s"], rel=1e-2)
        assert record["launch_wall_s"] > record["wall_time_s"] > 0


def test_summary_groups_by_strategy_and_size_and_the_plot_is_written(suite: tuple[Path, int]) -> None:
    out, _ = suite
    summary = summarize(json.loads((out / "results.json").read_text()))
    assert [(s["strategy"], s["size"], s["runs"], s["success_rate"]) for s in summary] == [
        ("kinematic NWES low", "4x4", 1, 1.0), ("kinematic NWES low", "5x5", 1, 1.0),
        ("kinematic SWEN low", "4x4", 1, 1.0), ("kinematic SWEN low", "5x5", 1, 1.0)]
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_option_is_one_line_and_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--sizes", "8by8"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "8by8" in err[-1] and "Traceback" not in "\n".join(err)
