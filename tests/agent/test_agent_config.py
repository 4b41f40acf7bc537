"""config.conf loading, validation through the single range table, and CLI overrides."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import pytest

from actors.agent.config import (
    OVERRIDES,
    SECTIONS,
    SPECS,
    ConfigError,
    apply_overrides,
    config_digest,
    load_config,
    parse_priority,
    value_of,
)
from actors.controller.strategies import strategy_names

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "config.conf"
MAZE = ROOT / "mazes" / "maze_1.txt"
NUMERIC = [sk for sk, spec in SPECS.items() if spec.kind in ("int", "float")]
FLOATS = [sk for sk, spec in SPECS.items() if spec.kind == "float"]
MALFORMED = {
    "int": "8.5",
    "float": "fast",
    "choice": "bogus",
    "onoff": "yes",
    "priority": "NNNN",
    "file": "no/such/maze.txt",
    "text": "",
    "name": "a b",
    "endpoints": "127.0.0.1:7447",
    "strategy": "bogus",
    "realism": "moon",
}
"""A malformed value for each kind, and the words its message must hold (besides the value)."""


LISTED_BY = {("ROBOT", "strategy"): "python -m actors.controller.strategies"}
"""Keys whose choices a registry holds: the shipped file names the command that lists them."""


def allowed_text(section: str, key: str) -> str:
    """What a message about this key must state as allowed."""
    spec = SPECS[section, key]
    if spec.kind in ("int", "float"):
        return spec.range_text
    if spec.kind == "choice":
        return ", ".join(spec.choices)
    return {
        "onoff": "on, off",
        "priority": "NORTH, SOUTH, EAST, WEST",
        "file": "no such file",
        "text": "empty",
        "name": "letters, digits",
        "endpoints": "<protocol>/<address>",
        "strategy": ", ".join(strategy_names()),
        "realism": "is not one of ideal, car",
    }[spec.kind]


def write_config(
    tmp_path: Path,
    *,
    set_: dict[tuple[str, str], str] | None = None,
    drop: tuple[str, str] | None = None,
    extra: str = "",
) -> Path:
    """A copy of the shipped config (maze file made absolute) with lines changed."""
    changes = {("MAZE", "file"): str(MAZE), **(set_ or {})}
    out, section = [], ""
    for line in SHIPPED.read_text(encoding="utf-8").splitlines():
        header = re.fullmatch(r"\[(\w+)\]", line)
        if header:
            section = header.group(1)
        key = line.split("=", 1)[0].strip() if "=" in line and not line.startswith("#") else None
        if key is not None and (section, key) == drop:
            continue
        if key is not None and (section, key) in changes:
            line = f"{key} = {changes[section, key]}"
        out.append(line)
    path = tmp_path / "config.conf"
    path.write_text("\n".join(out) + "\n" + extra, encoding="utf-8")
    return path


def error_of(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert "\n" not in message
    return message


# --- the shipped file --------------------------------------------------------------------


def test_shipped_config_loads_with_the_decided_defaults() -> None:
    cfg = load_config(SHIPPED)
    robot = cfg.robot
    assert (robot.speed, robot.rot_speed, robot.safe_dist, robot.safe_side_dist) == (8, 2, 0.20, 0.12)
    assert robot.max_rot_attempts == 20 and robot.seed == 0
    assert robot.priority_list == ["NORTH", "WEST", "EAST", "SOUTH"]
    assert robot.intelligence == "low" and robot.auto_balancing is True
    assert robot.junction_distance_m == pytest.approx(0.47 / 2)
    assert cfg.maze_number == 1 and cfg.maze_file == MAZE
    assert (cfg.corridor_m, cfg.wall_m) == (0.47, 0.10)
    assert (cfg.log_folder, cfg.log_ext, cfg.severity) == ("logs", "log", "mid")
    assert (cfg.zenoh_mode, cfg.zenoh_connect, cfg.namespace) == ("peer", [], "mp")
    assert cfg.zenoh_listen == []  # launch's hub: the first free port from 7447
    assert cfg.source == SHIPPED


def test_shipped_file_has_exactly_the_table_keys_in_order() -> None:
    parser_keys = []
    section = ""
    for line in SHIPPED.read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        elif "=" in line and not line.startswith("#"):
            parser_keys.append((section, line.split("=", 1)[0].strip()))
    assert parser_keys == list(SPECS)


@pytest.mark.parametrize(("section", "key"), list(SPECS))
def test_shipped_comments_document_the_table_range(section: str, key: str) -> None:
    """The comment block above each key states the table's range or choices."""
    lines = SHIPPED.read_text(encoding="utf-8").splitlines()
    at = next(i for i, line in enumerate(lines) if re.match(rf"{key}\s*=", line))
    comment = []
    for line in reversed(lines[:at]):
        if not line.startswith("#"):
            break
        comment.append(line)
    text = " ".join(comment)
    assert text, f"{key} has no comment"
    spec = SPECS[section, key]
    if spec.kind in ("int", "float"):
        fmt = "d" if spec.kind == "int" else spec.fmt
        assert f"[Min, Max] = [{spec.lo:{fmt}}, {spec.hi:{fmt}}]" in text
    if (section, key) in LISTED_BY:
        assert f"`{LISTED_BY[section, key]}` lists" in text
    elif spec.kind == "choice":
        assert f"[{', '.join(spec.choices)}]" in text


# --- each key: missing, malformed, out of range, non-finite, unknown ------------------------


@pytest.mark.parametrize(("section", "key"), list(SPECS))
def test_a_missing_key_takes_the_shipped_value(tmp_path: Path, section: str, key: str) -> None:
    shipped = load_config(SHIPPED)
    cfg = load_config(write_config(tmp_path, drop=(section, key)))
    assert value_of(cfg, section, key) == value_of(shipped, section, key)


@pytest.mark.parametrize("section", SECTIONS)
def test_a_missing_section_takes_the_shipped_values(tmp_path: Path, section: str) -> None:
    kept, inside = [], False
    for line in write_config(tmp_path).read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            inside = line == f"[{section}]"
        if not inside:
            kept.append(line)
    path = tmp_path / "config.conf"
    path.write_text("\n".join(kept) + "\n", encoding="utf-8")
    shipped, cfg = load_config(SHIPPED), load_config(path)
    assert all(value_of(cfg, s, k) == value_of(shipped, s, k) for s, k in SPECS if s == section)


def test_a_file_of_only_the_keys_it_changes(tmp_path: Path) -> None:
    path = tmp_path / "elsewhere" / "mine.conf"
    path.parent.mkdir()
    path.write_text("[ROBOT]\nspeed = 9\npriority_list = SWEN\n", encoding="utf-8")
    cfg = load_config(path)
    assert cfg.robot.speed == 9 and cfg.robot.priority_list == ["SOUTH", "WEST", "EAST", "NORTH"]
    assert cfg.maze_file == MAZE  # the shipped [MAZE] file, relative to the shipped file's folder
    assert cfg.source == path.resolve() and cfg.robot.rot_speed == load_config(SHIPPED).robot.rot_speed
    assert load_config(write_empty(tmp_path)).robot == load_config(SHIPPED).robot


def write_empty(tmp_path: Path) -> Path:
    path = tmp_path / "empty.conf"
    path.write_text("# nothing changed\n", encoding="utf-8")
    return path


def test_a_missing_maze_file_names_every_path_tried(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "conf").mkdir()
    path = tmp_path / "conf" / "mine.conf"
    path.write_text("[MAZE]\nfile = mazes/none.txt\n", encoding="utf-8")
    message = error_of(path)
    tried = [tmp_path / "conf" / "mazes" / "none.txt", tmp_path / "mazes" / "none.txt", ROOT / "mazes" / "none.txt"]
    assert message == f"{path}: [MAZE] file = mazes/none.txt: no such file (tried {', '.join(map(str, tried))})"


def test_a_relative_maze_file_is_looked_for_in_the_config_folder_then_here_then_the_project(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "conf").mkdir()
    path = tmp_path / "conf" / "mine.conf"
    path.write_text("[MAZE]\nfile = mazes/maze_1.txt\n", encoding="utf-8")
    assert load_config(path).maze_file == MAZE  # neither beside the file nor here: the project's
    (tmp_path / "mazes").mkdir()
    (tmp_path / "mazes" / "maze_1.txt").write_text(MAZE.read_text())
    assert load_config(path).maze_file == tmp_path / "mazes" / "maze_1.txt"
    (tmp_path / "conf" / "mazes").mkdir()
    (tmp_path / "conf" / "mazes" / "maze_1.txt").write_text(MAZE.read_text())
    assert load_config(path).maze_file == tmp_path / "conf" / "mazes" / "maze_1.txt"


def test_misspelt_section_is_refused_by_name(tmp_path: Path) -> None:
    path = write_config(tmp_path)
    path.write_text(path.read_text(encoding="utf-8").replace("[ROBOT]", "[ROBTO]"), encoding="utf-8")
    assert error_of(path) == f"{path}: [ROBTO]: unknown section (expected ROBOT, MAZE, UTILITY, ZENOH)"


@pytest.mark.parametrize(("section", "key"), list(SPECS))
def test_malformed_value_names_section_key_value_and_allowed(
    tmp_path: Path, section: str, key: str
) -> None:
    bad = MALFORMED[SPECS[section, key].kind]
    path = write_config(tmp_path, set_={(section, key): bad})
    message = error_of(path)
    assert message.startswith(f"{path}: [{section}] {key} = {bad}: ")
    assert allowed_text(section, key) in message


@pytest.mark.parametrize(("section", "key"), NUMERIC)
@pytest.mark.parametrize("side", ["below", "above"])
def test_out_of_range_names_the_range(tmp_path: Path, section: str, key: str, side: str) -> None:
    spec = SPECS[section, key]
    assert spec.lo is not None and spec.hi is not None
    if spec.kind == "int":
        value = str(int(spec.lo) - 1 if side == "below" else int(spec.hi) + 1)
    else:
        step = (spec.hi - spec.lo) / 10
        value = f"{spec.lo - step if side == 'below' else spec.hi + step:.4g}"
    path = write_config(tmp_path, set_={(section, key): value})
    assert error_of(path) == f"{path}: [{section}] {key} = {value}: out of range {spec.range_text}"


@pytest.mark.parametrize(("section", "key"), NUMERIC)
def test_range_bounds_are_accepted(tmp_path: Path, section: str, key: str) -> None:
    spec = SPECS[section, key]
    for bound in (spec.lo, spec.hi):
        text = str(int(bound)) if spec.kind == "int" else repr(bound)  # type: ignore[arg-type]  # a numeric key has both bounds
        cfg = load_config(write_config(tmp_path, set_={(section, key): text}))
        field = {"maze_number": cfg.maze_number, "corridor_m": cfg.corridor_m, "wall_m": cfg.wall_m}
        value = field[key] if section == "MAZE" else getattr(cfg.robot, key)
        assert value == bound


@pytest.mark.parametrize(("section", "key"), FLOATS)
@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "1e999"])
def test_non_finite_numbers_are_refused(tmp_path: Path, section: str, key: str, bad: str) -> None:
    path = write_config(tmp_path, set_={(section, key): bad})
    assert f"[{section}] {key} = {bad}: not a finite number" in error_of(path)


@pytest.mark.parametrize("bad", ["8,5", "1_0", "0x8", "8 m", ""])
def test_malformed_numbers_are_refused(tmp_path: Path, bad: str) -> None:
    path = write_config(tmp_path, set_={("ROBOT", "speed"): bad})
    assert error_of(path) == f"{path}: [ROBOT] speed = {bad}: not a number (allowed 5–10)"


def test_int_key_refuses_a_fraction(tmp_path: Path) -> None:
    path = write_config(tmp_path, set_={("ROBOT", "max_rot_attempts"): "20.0"})
    assert error_of(path).endswith("max_rot_attempts = 20.0: not an integer (allowed 1–100)")


@pytest.mark.parametrize("section", SECTIONS)
def test_unknown_key_is_refused_by_name(tmp_path: Path, section: str) -> None:
    text = SHIPPED.read_text(encoding="utf-8").replace(f"[{section}]\n", f"[{section}]\nsped = 8\n")
    path = tmp_path / "config.conf"
    path.write_text(text.replace("mazes/maze_1.txt", str(MAZE)), encoding="utf-8")
    message = error_of(path)
    assert message.startswith(f"{path}: [{section}] sped: unknown key (expected ")


def test_original_coppelia_section_and_default_section_are_refused(tmp_path: Path) -> None:
    path = write_config(tmp_path, extra="[COPPELIA]\nip = 127.0.0.1\nport = 19997\n")
    assert "[COPPELIA]: unknown section" in error_of(path)
    path = write_config(tmp_path, extra="[DEFAULT]\nspeed = 9\n")
    assert "[DEFAULT]: unknown section" in error_of(path)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("speed = 8\n", "line 1: 'speed = 8' before any [SECTION] header"),
        ("[ROBOT]\nspeed = 8\nspeed = 9\n", "line 3: [ROBOT] speed: duplicate key"),
        ("[ROBOT]\n[ROBOT]\n", "line 2: [ROBOT]: duplicate section"),
        ("[ROBOT]\njust words\n", "line 2: 'just words' is not 'key = value'"),
    ],
)
def test_syntax_errors_name_the_line(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "config.conf"
    path.write_text(text, encoding="utf-8")
    assert error_of(path) == f"{path}: {expected}"


def test_unreadable_files_are_one_line_errors(tmp_path: Path) -> None:
    assert error_of(tmp_path / "absent.conf").endswith("absent.conf: cannot read: No such file or directory")
    binary = tmp_path / "binary.conf"
    binary.write_bytes(b"[ROBOT]\nspeed = \xff\n")
    assert error_of(binary) == f"{binary}: not UTF-8 text"


def test_values_parse_to_their_types(tmp_path: Path) -> None:
    path = write_config(
        tmp_path,
        set_={
            ("ROBOT", "speed"): "9.5  # faster",
            ("ROBOT", "priority_list"): "SWEN",
            ("ROBOT", "auto_balancing"): "off",
            ("ROBOT", "intelligence"): "mid",
            ("ZENOH", "connect"): "tcp/192.168.1.20:7447, tls/car.local:7448",
            ("ZENOH", "listen"): "tcp/0.0.0.0:7447",
            ("ZENOH", "mode"): "client",
        },
    )
    cfg = load_config(path)
    assert cfg.robot.speed == 9.5 and cfg.robot.auto_balancing is False
    assert cfg.robot.priority_list == ["SOUTH", "WEST", "EAST", "NORTH"]
    assert cfg.robot.intelligence == "mid" and cfg.zenoh_mode == "client"
    assert cfg.zenoh_connect == ["tcp/192.168.1.20:7447", "tls/car.local:7448"]
    assert cfg.zenoh_listen == ["tcp/0.0.0.0:7447"]


def test_maze_file_is_relative_to_the_config_folder(tmp_path: Path) -> None:
    (tmp_path / "mazes").mkdir()
    (tmp_path / "mazes" / "m.txt").write_text(MAZE.read_text())
    path = write_config(tmp_path, set_={("MAZE", "file"): "mazes/m.txt"})
    assert load_config(path).maze_file == tmp_path / "mazes" / "m.txt"


# --- priority ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    ["SWEN", "swen", "S,W,E,N", "S, W, E, N", "S W E N", "SOUTH, WEST, EAST, NORTH", "south,West,E,NORTH"],
)
def test_priority_forms(text: str) -> None:
    assert parse_priority(text) == ["SOUTH", "WEST", "EAST", "NORTH"]


def test_news_is_a_word_of_letters() -> None:
    assert parse_priority("NEWS") == ["NORTH", "EAST", "WEST", "SOUTH"]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("SWE", "exactly once"),
        ("SSEN", "exactly once"),
        ("SWENN", "exactly once"),
        ("SWEX", "unknown direction 'SWEX'"),
        ("NORTH, SOUTH, EAST", "exactly once"),
        ("NORTH, SOUTH, EAST, WEST, NORTH", "exactly once"),
        ("S, W, E, X", "unknown direction 'X'"),
        ("NORHT, S, E, W", "unknown direction 'NORHT'"),
        ("", "exactly once"),
    ],
)
def test_bad_priorities_are_one_line_errors(text: str, reason: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_priority(text)
    assert str(info.value).startswith(f"priority list {text!r}: ")
    assert reason in str(info.value) and "\n" not in str(info.value)


# --- overrides ---------------------------------------------------------------------------


def test_overrides_replace_only_what_is_given(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    cfg = load_config(SHIPPED)
    (tmp_path / "other.txt").write_text(MAZE.read_text())
    monkeypatch.chdir(tmp_path)
    new = apply_overrides(cfg, priority="SWEN", speed="10", intelligence="mid", seed="7", maze="other.txt")
    assert new.robot.priority_list == ["SOUTH", "WEST", "EAST", "NORTH"]
    assert (new.robot.speed, new.robot.intelligence, new.robot.seed) == (10.0, "mid", 7)
    assert new.maze_file == tmp_path / "other.txt"
    assert new.robot.rot_speed == cfg.robot.rot_speed and new.namespace == cfg.namespace
    assert apply_overrides(cfg) == cfg
    assert cfg.robot.speed == 8  # the original is untouched


def test_overrides_accept_typed_values() -> None:
    new = apply_overrides(load_config(SHIPPED), speed=5, seed=3)
    assert (new.robot.speed, new.robot.seed) == (5.0, 3)


@pytest.mark.parametrize(
    ("option", "text"),
    [
        ("speed", "12"),
        ("speed", "nan"),
        ("speed", "fast"),
        ("priority", "SWEX"),
        ("priority", "SSEN"),
        ("intelligence", "smart"),
        ("seed", "-1"),
        ("seed", "1.5"),
        ("maze", "no/such.txt"),
    ],
)
def test_bad_overrides_name_the_option_with_the_file_reason(
    tmp_path: Path, option: str, text: str
) -> None:
    """Same table, same reason as the file loader; only the prefix names the option."""
    with pytest.raises(ConfigError) as info:
        apply_overrides(load_config(SHIPPED), **{option: text})
    message = str(info.value)
    assert message.startswith(f"--{option} {text}: ") and "\n" not in message
    section, key = OVERRIDES[option].section, OVERRIDES[option].key
    if option != "maze":  # a relative maze path is taken from another folder
        file_message = error_of(write_config(tmp_path, set_={(section, key): text}))
        assert file_message.split(f" = {text}: ", 1)[1] == message.split(": ", 1)[1]


def test_speed_override_message() -> None:
    with pytest.raises(ConfigError, match=r"^--speed 12: out of range 5–10$"):
        apply_overrides(load_config(SHIPPED), speed="12")


# --- digest ------------------------------------------------------------------------------


def test_digest_follows_the_content(tmp_path: Path) -> None:
    path = write_config(tmp_path)
    first = config_digest(path)
    assert first == hashlib.sha256(path.read_bytes()).hexdigest()
    path.write_text(path.read_text().replace("speed = 8", "speed = 9"))
    assert config_digest(path) != first
    with pytest.raises(ConfigError, match="cannot read"):
        config_digest(tmp_path / "gone.conf")


def test_an_empty_maze_number_leaves_the_results_to_the_maze_file_name(tmp_path: Path) -> None:
    cfg = load_config(write_config(tmp_path, set_={("MAZE", "maze_number"): ""}))
    assert cfg.maze_number is None and cfg.maze_file.name == "maze_1.txt"


def test_another_maze_on_the_command_line_names_the_results_after_its_file(tmp_path: Path) -> None:
    cfg = load_config(write_config(tmp_path))
    assert cfg.maze_number == 1
    assert apply_overrides(cfg, maze=str(MAZE)).maze_number == 1  # the file's own maze keeps its number
    other = apply_overrides(cfg, maze=str(ROOT / "mazes" / "gen_8x8_s3.txt"))
    assert other.maze_number is None and other.maze_file.name == "gen_8x8_s3.txt"
