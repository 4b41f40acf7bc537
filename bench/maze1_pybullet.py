"""Maze_1 SWEN on the PyBullet body at the report's settings: the whole actor system vs a bare loop.

Prints robot time to the exit, wall time, real-time factor and balance events of
``launch.py --body pybullet`` (logger, body, controller and agent over Zenoh), and, as the
baseline measured in the same run, the wall time of a bare in-process PyBullet loop that replays
the same wheel commands (``apply`` + ``sense`` only) and of the in-process Controller+PyBullet
loop that recorded them; then the ratios to the bare loop. Each is measured REPEATS times,
interleaved: the overhead is given as the ratio of the best times (the machine may be shared)
and as the median of each whole-system run over the bare loop measured just before it (a
machine that slows down or speeds up for a while moves both of a pair). Each whole-system run
is paired with one of ``launch.py --insecure`` (no authentication nor access control), and the
default's cost over it is printed the same two ways. Asserts nothing.

    python -m bench.maze1_pybullet [--speed 8] [--repeat 3]
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bridge import prologue
from actors.agent.config import apply_overrides, load_config
from actors.agent.results import RunRecord, read_run_json
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.registry import get_body
from world.robot_model import FREENOVE_4WD
from actors.controller.core import Controller
from bridge.messages import ControllerConfig
from bridge.session import free_loopback_endpoint
from world.geometry import World, build_world
from world.maze_file import load_maze

ROOT = Path(__file__).resolve().parents[1]
MAZE_1 = ROOT / "mazes" / "maze_1.txt"
REFERENCE = ROOT / "tests" / "data" / "maze_1_published_runs.json"
"""The repository's copy of shared/reference/maze_1_published_runs.json."""
RUN = "Maze_1_SWEN_0"
TARGET_ROBOT_S = 250.0
TARGET_RTF = 25.0
TARGET_RATIO = 1.15
REPEATS = 3


TARGET_SECURE = 1.02
"""A default launch (authentication and access control on every link) may cost 2 % over --insecure."""


def in_process(world: World, config: ControllerConfig) -> tuple[list[tuple[float, float]], float, bool]:
    """Controller + PyBulletSim in one lockstep loop until the run ends: the commands applied, wall s, solved."""
    sim = get_body("pybullet").make(world=world, noise_sigma_m=0.0, seed=0, gui=False)
    ctl = Controller(config=config)
    delayed = DelayedWheels(core=sim)
    commands: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    while not ctl.finished:
        wheels = ctl.step(frame_of(sim, len(commands)))
        ctl.drain_events()
        commands.append(delayed.acting)
        delayed.step(wheels)
    wall_s = time.perf_counter() - t0
    sim.close()
    return commands, wall_s, bool(ctl.result and ctl.result.solved)


def bare_loop(world: World, commands: list[tuple[float, float]]) -> tuple[float, bool]:
    """Replay the commands with sense + apply only (the physics and the rays): wall s, gate seen."""
    sim = get_body("pybullet").make(world=world, noise_sigma_m=0.0, seed=0, gui=False)
    t0 = time.perf_counter()
    for left, right in commands:
        sim.sense()
        sim.apply(left, right)
    gate = sim.sense().gate
    wall_s = time.perf_counter() - t0
    sim.close()
    return wall_s, gate


def whole_system(priority: str, speed: float, out: Path, *, insecure: bool = False) -> tuple[RunRecord, float, int]:
    """``launch.py --body pybullet`` as a subprocess (insecure: ``--insecure``, no authentication
    nor access control): run.json, launch wall s, exit status."""
    argv = [sys.executable, str(ROOT / "launch.py"), "--body", "pybullet", "--maze", str(MAZE_1), "--priority", priority,
            "--speed", f"{speed:g}", "--listen", free_loopback_endpoint(), "--out", str(out),
            "--store", str(out.parent / "store.jsonl"),  # not the user's run store
            *(["--insecure"] if insecure else [])]
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          timeout=1800)
    wall_s = time.perf_counter() - t0
    run_json = out / "run.json"
    if not run_json.exists():
        raise SystemExit(f"launch.py exited {proc.returncode} without run.json: {proc.stderr.strip()[-500:]}")
    return read_run_json(run_json), wall_s, proc.returncode


def measure(*, speed: float | None = None, repeat: int = REPEATS) -> dict[str, Any]:
    """Maze_1 SWEN at the report's settings (or at ``speed``): bare loop, in-process loop and the
    whole system, interleaved ``repeat`` times; the figures and every sample."""
    ref = json.loads(REFERENCE.read_text())[RUN]
    priority = "".join(name[0] for name in ref["priority_list"])
    app = apply_overrides(load_config(ROOT / "config.conf"), priority=priority, speed=speed or ref["speed"], maze=MAZE_1)
    config = app.robot
    world = build_world(load_maze(app.maze_file), corridor_m=app.corridor_m, wall_m=app.wall_m)
    commands, _, ctl_solved = in_process(world, config)
    bare, ctl, system, launch, insecure = [], [], [], [], []
    with tempfile.TemporaryDirectory(prefix="maze1_pybullet_") as tmp:
        for k in range(repeat):
            bare_s, bare_gate = bare_loop(world, commands)
            bare.append(bare_s)
            ctl.append(in_process(world, config)[1])
            run, launch_s, status = whole_system(priority, config.speed, Path(tmp) / f"run{k}")
            if not run.solved or run.wall_time_s is None:
                raise SystemExit(f"the whole-system run {k + 1} failed: {run.failure}")
            system.append(run.wall_time_s)
            launch.append(launch_s)
            open_run, _, _ = whole_system(priority, config.speed, Path(tmp) / f"open{k}", insecure=True)
            if not open_run.solved or open_run.wall_time_s is None:
                raise SystemExit(f"the --insecure run {k + 1} failed: {open_run.failure}")
            insecure.append(open_run.wall_time_s)
    return {"ref": ref, "priority": priority, "config": config, "maze": app.maze_file.name, "run": run,
            "status": status, "steps": len(commands), "ctl_solved": ctl_solved, "bare_gate": bare_gate,
            "bare": bare, "ctl": ctl, "system": system, "launch": launch, "insecure": insecure,
            "secure_ratio": min(system) / min(insecure),
            "secure_paired": statistics.median(s / o for s, o in zip(system, insecure)),
            "ratio": min(system) / min(bare),
            "paired": statistics.median(whole / base for whole, base in zip(system, bare))}


def report(fig: dict[str, Any]) -> None:
    """Print what ``measure`` found, against the targets."""
    ref, config = fig["ref"], fig["config"]
    run: RunRecord = fig["run"]
    bare_wall_s, ctl_wall_s, wall_s, launch_wall_s = min(fig["bare"]), min(fig["ctl"]), min(fig["system"]), min(fig["launch"])
    robot_s = run.sim_time_s or 0.0  # measure() refuses an unsolved run
    periods = round(robot_s / FREENOVE_4WD.control_period_s)
    print(f"{RUN}: {fig['maze']}, priority {fig['priority']}, speed {config.speed:g} rad/s, rot_speed "
          f"{config.rot_speed:g} rad/s (the report's: {ref['speed']:g}, {ref['rotation_speed']:g}), "
          "pybullet body")
    print(f"solved (whole system)            : {run.solved} "
          f"(exit status {fig['status']}; failure {run.failure})")
    print(f"robot time to the exit           : {robot_s:.1f} s (original {ref['execution_time_sec']:.1f} s; "
          f"target < {TARGET_ROBOT_S:g} s)")
    print(f"wall time (run.json)             : {wall_s:.2f} s{_samples(fig['system'])}")
    print(f"wall time of launch.py           : {launch_wall_s:.2f} s "
          f"(start-up and results included){_samples(fig['launch'])}")
    print(f"real-time factor                 : {robot_s / wall_s:.1f}x (target >= {TARGET_RTF:g}x)")
    print(f"balance_events                   : {run.balance_events} (original 10; target 0)")
    print(f"collisions                       : {run.collisions} (target 0)")
    print(f"control periods                  : {periods} whole system, {fig['steps']} in process "
          f"(solved {fig['ctl_solved']}; the replay ends in the gate: {fig['bare_gate']})")
    print(f"bare PyBullet loop (sense+apply) : {bare_wall_s:.2f} s{_samples(fig['bare'])}")
    print(f"in-process Controller+PyBullet   : {ctl_wall_s:.2f} s{_samples(fig['ctl'])}")
    print(f"whole system / bare loop         : {fig['ratio']:.3f} of the best times, {fig['paired']:.3f} median of "
          f"the {len(fig['bare'])} pairs (target <= {TARGET_RATIO:g}: "
          f"{_met(fig['ratio'])} / {_met(fig['paired'])})")
    print(f"in-process controller / bare loop: {ctl_wall_s / bare_wall_s:.3f}")
    print(f"whole system --insecure          : {min(fig['insecure']):.2f} s{_samples(fig['insecure'])}")
    print(f"default (auth + access) / open   : {fig['secure_ratio']:.3f} of the best times, "
          f"{fig['secure_paired']:.3f} median of the {len(fig['insecure'])} pairs (target <= {TARGET_SECURE:g}: "
          f"{'met' if fig['secure_ratio'] <= TARGET_SECURE else 'NOT met'} / "
          f"{'met' if fig['secure_paired'] <= TARGET_SECURE else 'NOT met'})")


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.maze1_pybullet", __doc__)
    parser.add_argument("--speed", type=float, default=None,
                        help="wheel speed, rad/s (default: the report's for this run, 10)")
    parser.add_argument("--repeat", type=int, default=REPEATS, help="runs of each kind (default %(default)s)")
    args = parser.parse_args(argv)
    if args.repeat < 1 or (args.speed is not None and args.speed <= 0):
        parser.error("--repeat must be >= 1 and --speed > 0")
    report(measure(speed=args.speed, repeat=args.repeat))
    return 0


def _met(ratio: float) -> str:
    return "met" if ratio <= TARGET_RATIO else "NOT met"


def _samples(values: list[float]) -> str:
    return f" (best of {', '.join(f'{v:.2f}' for v in values)})"


if __name__ == "__main__":
    raise SystemExit(main())
