"""What the Python API buys: warm robots against one launch per run, two jobs, the Gymnasium env.

1. ``--count`` generated 8x8 mazes (seeds 1 on) with the PyBullet body, SWEN, in blocks of
   ``--block``, each block run three ways in turn (the order turning from block to block, so
   that a shared machine's changing load weighs on each alike): every maze as its own
   ``launch.py``, one after another on one warm ``metalphoenix.Robot``, and on two warm robots
   at once (robots' starts counted; drawings made while the next run goes on, a block's last
   waited for). Runs per minute of the launches and of the one robot, and their ratio (target
   >= 1.8x); whether every run has the same tree, node counts, trajectory and distance in all
   three.
2. Two warm robots against one: the speed-up, beside the bound 2 / (the cores one warm run
   uses: CPU time of this process and the robot's actors during its runs over their wall
   time), and the share of the bound reached (target >= 85 %).
3. ``MetalPhoenix/Maze-v0`` steps per second: wheels on the kinematic and PyBullet bodies, the
   report's policy on the primitives (Maze_1).

    python -m bench.api [--count 40] [--block 5] [--no-draw]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import psutil

from bench.suite import ROOT, RunSpec, WarmJobs, robot_name, run_one, run_warm, suite_mazes

SAME = ("solved", "tree_dict", "number_of_nodes", "number_of_dead_end", "trajectory", "performed_com_actions",
        "distance_m", "sim_time_s", "collisions")
"""The run.json fields a warm run must share with its launch."""


def cpu_s(pids: list[int]) -> float:
    """CPU seconds so far of these processes (this one included by the caller's list)."""
    total = 0.0
    for pid in pids:
        try:
            times = psutil.Process(pid).cpu_times()
        except psutil.Error:
            continue
        total += times.user + times.system
    return total


def drawn(folder: Path, *, timeout_s: float = 60.0) -> None:
    """Until a warm run's drawings are written (tree.png, trajectory.png)."""
    deadline = time.monotonic() + timeout_s
    while not all((folder / name).exists() for name in ("tree.png", "trajectory.png")) and time.monotonic() < deadline:
        time.sleep(0.02)


def interleaved(specs: list[RunSpec], *, out: Path, draw: bool, block: int) -> dict[str, Any]:
    """The mazes in blocks of ``block``, each block run three ways in turn: every maze as its own
    launch, on one warm robot, and on two warm robots at once; the order of the three turns
    from block to block, so that a shared machine's changing load weighs on each alike. A warm
    run's drawings are made while its next run goes on, as in mp-bench; a block's time ends once
    the last of them is written, so none is made during another mode's runs. The robots' starts
    count to their times, and the one robot's CPU (this process and its actors, during its runs)
    gives the cores one run uses."""
    one, two = WarmJobs(jobs=1, out=out / "warm"), WarmJobs(jobs=2, out=out / "warm2")
    rows: dict[str, list[dict[str, Any]]] = {"cold": [], "warm": [], "warm2": []}
    wall_s = dict.fromkeys(rows, 0.0)
    warm_cpu_s = warm_runs_s = 0.0
    pids: list[int] = []

    def start(robots: WarmJobs, mode: str) -> None:
        started = time.monotonic()
        with robots.lend("pybullet") as robot:
            if mode == "warm":
                pids.extend([psutil.Process().pid, *robot.pids.values()])
        wall_s[mode] += time.monotonic() - started

    def warm_run(spec: RunSpec, robots: WarmJobs, mode: str) -> dict[str, Any]:
        return run_warm(spec, robots=robots, out=out / mode / "runs" / spec.run_id, store=out / mode / "store.jsonl",
                        draw=draw)

    try:
        start(one, "warm")
        start(two, "warm2")
        start(two, "warm2")  # the second slot: both robots are up before the first block
        with ThreadPoolExecutor(max_workers=2) as pool:
            for first in range(0, len(specs), block):
                chunk = specs[first:first + block]
                turn = first // block % 3
                for mode in (("cold", "warm", "warm2")[turn:] + ("cold", "warm", "warm2")[:turn]):
                    cpu_before, started = cpu_s(pids), time.monotonic()
                    if mode == "cold":
                        rows[mode] += [run_one(spec, out=out / "cold" / "runs" / spec.run_id, robot=robot_name(),
                                               store=out / "cold" / "store.jsonl") for spec in chunk]
                    elif mode == "warm":
                        rows[mode] += [warm_run(spec, one, mode) for spec in chunk]
                    else:
                        rows[mode] += list(pool.map(lambda spec: warm_run(spec, two, "warm2"), chunk))
                    if draw and mode != "cold":
                        for spec in chunk:
                            drawn(out / mode / "runs" / spec.run_id)
                    wall_s[mode] += time.monotonic() - started
                    if mode == "warm":
                        warm_runs_s += time.monotonic() - started
                        warm_cpu_s += cpu_s(pids) - cpu_before
                for k, spec in enumerate(chunk, start=first):
                    print(f"  {k + 1}/{len(specs)} {spec.maze.stem}: launch {rows['cold'][k]['launch_wall_s']:.1f} s, "
                          f"warm {rows['warm'][k]['launch_wall_s']:.1f} s, "
                          f"two warm {rows['warm2'][k]['launch_wall_s']:.1f} s", flush=True)
    finally:
        one.close()
        two.close()
    return {"cold_s": wall_s["cold"], "warm_s": wall_s["warm"], "warm2_s": wall_s["warm2"], "warm_cpu_s": warm_cpu_s,
            "warm_runs_s": warm_runs_s, **rows}


def record(out: Path, row: dict[str, Any]) -> dict[str, Any]:
    run: dict[str, Any] = json.loads((out / "runs" / row["run"] / "run.json").read_text())
    return {name: run[name] for name in SAME}


def gym_steps_per_s() -> dict[str, float]:
    """Steps per second of the environment: wheels (kinematic, pybullet), primitives (policy)."""
    import gymnasium
    import numpy as np

    import metalphoenix  # noqa: F401  (registers the environment)
    from actors.agent.config import apply_overrides, load_config
    from metalphoenix.policy import ReportPolicy

    rates: dict[str, float] = {}
    for body, steps in (("kinematic", 20_000), ("pybullet", 4_000)):
        env = gymnasium.make("MetalPhoenix/Maze-v0", body=body, size=(8, 8))
        env.reset(seed=1)
        rng = np.random.default_rng(1)
        started = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(rng.uniform(-10.0, 10.0, size=2))
            if terminated or truncated:
                env.reset()
        rates[f"wheels, {body} (steps/s)"] = steps / (time.perf_counter() - started)
        env.close()
    robot = apply_overrides(load_config(ROOT / "config.conf"), priority="SWEN").robot
    env = gymnasium.make("MetalPhoenix/Maze-v0", maze=ROOT / "mazes" / "maze_1.txt", actions="primitives", config=robot)
    policy = ReportPolicy(config=robot)
    obs, info = env.reset(seed=0)
    steps, started = 0, time.perf_counter()
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        steps += 1
        if terminated or truncated:
            break
    wall_s = time.perf_counter() - started
    rates["primitives, kinematic, Maze_1 (steps/s)"] = steps / wall_s
    rates["primitives, kinematic, Maze_1 (control periods/s)"] = info["t_s"] / 0.05 / wall_s
    return rates


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.api", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=40, help="generated 8x8 mazes (default %(default)s)")
    parser.add_argument("--no-draw", dest="draw", action="store_false", help="warm robots draw nothing")
    parser.add_argument("--block", type=int, default=5, help="mazes launched, then run warm, in turn (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="results folder (default runs/bench-api-<time>/)")
    args = parser.parse_args(argv)
    if args.count < 1 or args.block < 1:
        parser.error("--count and --block must be >= 1")
    out = (args.out or ROOT / "runs" / time.strftime("bench-api-%Y%m%d-%H%M%S")).resolve()
    load_before = psutil.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mp-bench-api-") as tmp:
        mazes = suite_mazes(folder=Path(tmp), shipped=False, sizes=[(8, 8)], seeds=range(1, args.count + 1))
        specs = [RunSpec(maze=path, width=w, height=h, body="pybullet", priority="SWEN") for path, w, h in mazes]
        print(f"one launch per run, one warm robot and two warm robots, {args.block} mazes each in turn:", flush=True)
        pair = interleaved(specs, out=out, draw=args.draw, block=args.block)
    cold, warm, two = pair["cold"], pair["warm"], pair["warm2"]
    cold_s, warm_s, two_s = pair["cold_s"], pair["warm_s"], pair["warm2_s"]
    same = sum(record(out / "cold", a) == record(out / "warm", b) == record(out / "warm2", c)
               for a, b, c in zip(cold, warm, two))
    cores = pair["warm_cpu_s"] / pair["warm_runs_s"]
    bound = 2.0 / cores
    speedup = warm_s / two_s
    rates = gym_steps_per_s()
    n = len(specs)
    results = {
        "runs": n, "block": args.block, "load_before": load_before, "load_after": psutil.getloadavg()[0], "draw": args.draw,
        "cold": {"wall_s": cold_s, "runs_per_min": 60 * n / cold_s, "solved": sum(bool(r["solved"]) for r in cold)},
        "warm": {"wall_s": warm_s, "runs_per_min": 60 * n / warm_s, "solved": sum(bool(r["solved"]) for r in warm)},
        "warm_two_jobs": {"wall_s": two_s, "runs_per_min": 60 * n / two_s,
                          "solved": sum(bool(r["solved"]) for r in two)},
        "warm_over_cold": (60 * n / warm_s) / (60 * n / cold_s), "same_runs": same,
        "cores_one_run": cores, "bound": bound, "speedup_two_jobs": speedup, "share_of_bound": speedup / bound,
        "gym": rates,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "api.json").write_text(json.dumps(results, indent=2) + "\n")
    print(f"{n} generated 8x8 mazes, pybullet, SWEN (load {load_before:.1f} before, {results['load_after']:.1f} after)")
    for name in ("cold", "warm", "warm_two_jobs"):
        r = results[name]
        print(f"  {name:14s} {r['wall_s']:7.1f} s wall  {r['runs_per_min']:5.1f} runs/min  solved {r['solved']}/{n}")
    print(f"warm / one launch per run: {results['warm_over_cold']:.2f}x runs per minute (target >= 1.8x); "
          f"same trees, counts, trajectories and distances: {same}/{n}")
    print(f"two warm robots / one: {speedup:.2f}x; bound 2 / {cores:.2f} cores one run uses = {bound:.2f}x; "
          f"{100 * speedup / bound:.0f} % of the bound (target >= 85 %)")
    for name, rate in rates.items():
        print(f"gym {name}: {rate:,.0f}")
    print(f"results: {out}/ (api.json, cold/, warm/, warm2/)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
