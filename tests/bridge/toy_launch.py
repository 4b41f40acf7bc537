"""A launch for the supervisor tests: logger + toy actors under bridge.supervisor.

``python -m tests.bridge.toy_launch HUB ROBOT LOGDIR [--final-exit-after S] [--freeze NAME] [--busy]
[--startup-timeout S] [--body-spin-first S] [--body-sleep-first S]``
prints one line per child pid (``pid NAME PID``), ``all alive`` once every actor is, then the outcome.
"""

from __future__ import annotations

import argparse
import sys

from bridge.keys import Keys
from bridge.session import Endpoints
from bridge.supervisor import ActorSpec, Supervisor


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("hub")
    parser.add_argument("robot")
    parser.add_argument("logdir")
    parser.add_argument("--final-exit-after", default=None)
    parser.add_argument("--freeze", default=None)
    parser.add_argument("--busy", action="store_true", help="body, controller and agent loops compute")
    parser.add_argument("--startup-timeout", type=float, default=30.0)
    parser.add_argument("--body-spin-first", default=None, help="the body burns this many CPU seconds first")
    parser.add_argument("--body-sleep-first", default=None, help="the body sleeps this long first")
    args = parser.parse_args()
    py = sys.executable
    common = ["--robot", args.robot, "--connect", args.hub]
    busy = ["--busy"] if args.busy else []
    final = [py, "-m", "tests.bridge.toy_actors", "sleeper", "--name", "agent", *busy, *common]
    if args.final_exit_after:
        final += ["--exit-after", args.final_exit_after]
    specs = [ActorSpec(name="logger", argv=[py, "-m", "actors.logger", "--log-folder", args.logdir, "--no-echo", *common])]
    for name in ("body", "controller"):
        argv = [py, "-m", "tests.bridge.toy_actors", "sleeper", "--name", name, *busy, *common]
        if name == args.freeze:
            argv += ["--freeze-after", "1.0"]
        if name == "body" and args.body_spin_first:
            argv += ["--spin-first", args.body_spin_first]
        if name == "body" and args.body_sleep_first:
            argv += ["--sleep-first", args.body_sleep_first]
        specs.append(ActorSpec(name=name, argv=argv))
    specs.append(ActorSpec(name="agent", argv=final))
    sup = Supervisor(specs=specs, keys=Keys(robot=args.robot), hub=Endpoints(mode="router", listen=(args.hub,)), final="agent",
                     startup_timeout_s=args.startup_timeout)

    import asyncio

    async def run():  # type: ignore[no-untyped-def]
        task = asyncio.ensure_future(sup.run())
        while len(sup.procs) < len(specs) and not task.done():
            await asyncio.sleep(0.05)
        for name, proc in sup.procs.items():
            print(f"pid {name} {proc.pid}", flush=True)
        while not task.done() and len(sup.alive) < len(specs):
            await asyncio.sleep(0.05)
        if not task.done():
            print("all alive", flush=True)
        return await task

    outcome = asyncio.run(run())
    print(f"outcome status={outcome.status} final={outcome.final_status} failed={outcome.failed_actor} message={outcome.message}", flush=True)
    return outcome.status


if __name__ == "__main__":
    sys.exit(main())
