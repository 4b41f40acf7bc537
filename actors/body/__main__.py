"""``python -m actors.body --kind KIND --maze FILE``: run a body actor alone.

On the car's Raspberry Pi, for example: ``python -m actors.body --kind freenove
--listen tls/0.0.0.0:7447 --tls-cert car.pem --tls-key car.key --credentials car.txt --users
users.txt`` and on the laptop ``python launch.py --body remote --connect tls/<pi>:7447 --tls-ca
ca.pem --credentials laptop.txt --users users.txt`` (docs/security.md).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from bridge.access import peer_body_access, write_access_file
from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import add_actor_args, endpoints_from_args, keys_from_args
from bridge.session import DEFAULT_HUB
from actors.body.actor import BodyActor
from actors.body.faults import Fault, FaultyBody, parse_fault
from actors.body.realism import Realism, make_realistic, parse_realism
from actors.body.registry import DEFAULT_BODY, BodyCore, bodies, get_body
from bridge.messages import NewRun
from world.cli import add_world_args, world_from_args
from world.geometry import World, build_world
from world.maze_file import load_maze


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.body", __doc__)
    local = {name: kind for name, kind in bodies().items() if kind.local}
    parser.add_argument("--kind", default=DEFAULT_BODY, choices=tuple(local), help="body kind (default %(default)s): "
                        + "; ".join(f"{name}: {kind.description.rstrip('.')}" for name, kind in local.items()))
    add_world_args(parser, maze_help="maze file (simulated bodies)")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA_M", help="sensor noise sigma, metres")
    parser.add_argument("--seed", type=int, default=0, help="noise seed")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a sensor fault (repeatable): KIND:SENSORS[=VALUE][@START_S[+DURATION_S]], "
                        "e.g. stuck:front=0.3@20, dropout:all@30+1, noise:left,right=0.01")
    parser.add_argument("--realism", default="ideal", metavar="PROFILE",
                        help="the car's imperfections: ideal (default), car, car,-EFFECT... (docs/realism.md)")
    parser.add_argument("--gui", action="store_true", help="PyBullet window")
    parser.add_argument("--realtime", action="store_true", help="run at wall-clock rate instead of lockstep")
    cars = " or ".join(name for name, kind in local.items() if kind.hardware)
    parser.add_argument("--hardware", default="real", choices=("real", "fake"),
                        help=f"{cars} body: the car's hardware (default) or its hardware-free double")
    parser.add_argument("--car", type=Path, default=None,
                        help=f"{cars} body: car file, wiring and calibration (default ~/.config/metalphoenix/freenove.json)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), role="body")
    args = parser.parse_args(argv)
    kind = get_body(args.kind)
    try:
        world = world_from_args(args)
        faults = [parse_fault(text) for text in args.fault]
        realism = parse_realism(args.realism)
        if not realism.ideal and not kind.simulated:
            raise ValueError(f"--realism {args.realism} needs a simulated body, not --kind {args.kind}")
    except ValueError as exc:
        return prologue.refuse(exc, prog="body")

    def core_of(world: World, *, noise_sigma_m: float, seed: int, realism: Realism, faults: list[Fault]) -> BodyCore:
        if realism.ideal:
            core = kind.make(world=world, noise_sigma_m=noise_sigma_m, seed=seed, gui=args.gui,
                             hardware=args.hardware, car_file=args.car)
        else:
            core = make_realistic(args.kind, world=world, realism=realism, seed=seed, noise_sigma_m=noise_sigma_m,
                                  gui=args.gui)
        return FaultyBody(core=core, faults=faults, seed=seed) if faults else core

    def make_core() -> BodyCore:
        return core_of(world, noise_sigma_m=args.noise, seed=args.seed, realism=realism, faults=faults)

    def remake(msg: NewRun) -> BodyCore:
        """The core of a warm robot's next run (bridge.messages.NewRun)."""
        new_world = build_world(load_maze(msg.maze_file, allow_loops=True), corridor_m=msg.corridor_m, wall_m=msg.wall_m)
        return core_of(new_world, noise_sigma_m=msg.noise_sigma_m, seed=msg.seed, realism=parse_realism(msg.realism),
                       faults=[parse_fault(text) for text in msg.faults])

    keys = keys_from_args(args)
    endpoints = endpoints_from_args(args)
    security = endpoints.security
    if security is not None and security.users is not None and security.access is None:
        # Alone with the user's users file (the car): what its peers may put on it, by key.
        access = write_access_file(peer_body_access(keys))
        endpoints = dataclasses.replace(endpoints, security=dataclasses.replace(security, access=access))
    actor = BodyActor(
        make_core=make_core, kind=args.kind, lockstep=kind.lockstep and not args.realtime, remake=remake,
        keys=keys, endpoints=endpoints, severity=args.severity,
    )
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())
