"""``MetalPhoenix/Maze-v0``: the robot in a maze as a Gymnasium environment, in process.

The body core (``KinematicSim`` or ``PyBulletSim``) runs in the environment's own process, with
no Zenoh and no actor: the fastest way to train or test a policy. Every step keeps the lockstep
rule of the body actor (actors.body.lockstep): an action answers the current observation and
acts from the next control period on, as on the real car.

Actions (``actions=``):

- ``"wheels"`` (default): ``Box(2)``, the left and right wheel speeds in rad/s; one step is one
  control period (50 ms of robot time). The observation is the frame the body sensed.
- ``"primitives"``: ``Discrete(15)``, the report's motion primitives (metalphoenix.primitives:
  START, STOP, BALANCE, RUN / ROTATE / GO_TO_JUNCTION toward N, S, E, W), each run to its end
  by the controller's own code (actors.controller.motion, its latency predictor and sensor
  guard), so one step spans many periods. The observation is the frame the controller decides
  on: the sensed frame predicted across the period its answer waits to act.

Observation: ``Box(5)`` float64, front / left / right in metres (-1.0: no reading), yaw in
degrees, gate 0 or 1 (metalphoenix.primitives). Reward per step: +1 when the exit gate is
reached, -0.01 per second of robot time, -0.1 per new wall contact. Terminated: the gate is
reached, or a primitive failed (``info["failure"]``, e.g. rotation attempts exhausted).
Truncated: the robot-time budget of the maze is spent (actors.agent.budget, or
``max_robot_time_s``).

``reset(seed=...)`` picks the maze: the given file, one of the given files, or (``maze=None``) a
generated perfect maze of ``size`` whose seed is drawn from the reset's generator.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from pathlib import Path
from typing import Any, Literal, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

from actors.agent.budget import robot_time_budget_s
from actors.agent.config import for_maze
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.registry import BodyCore, get_body
from world.robot_model import FREENOVE_4WD, Wheels
from actors.controller.base import Performed
from actors.controller.enums import ControllerFailure, Pair
from actors.controller.guard import SensorGuard
from actors.controller.latency import LatencyPredictor
from actors.controller.motion import STOP, Motion
from bridge.messages import ControllerConfig, Frame
from world.enums import Command
from metalphoenix.primitives import ACTIONS, OPEN, Observation, observation_of, pair_of
from world.geometry import World, build_world
from world.generator import generate_maze
from world.maze_file import MAX_SIDE, Maze, load_maze

GOAL_REWARD = 1.0
TIME_PENALTY_PER_S = 0.01
CONTACT_PENALTY = 0.1
MAX_WHEEL_RAD_S = 30.0
"""The action bound: what the body actor accepts (the controller asks at most ~12.5 rad/s)."""
MazeSource = str | Path | Sequence[str | Path] | None


class MazeEnv(gymnasium.Env[Observation, Any]):
    """A robot exploring one maze per episode (module docstring: spaces, reward, ends)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, *, maze: MazeSource = None, size: tuple[int, int] = (8, 8), body: str = "kinematic",
                 actions: Literal["wheels", "primitives"] = "wheels", config: ControllerConfig | None = None,
                 noise_sigma_m: float = 0.0, corridor_m: float = 0.47, wall_m: float = 0.10,
                 max_robot_time_s: float | None = None) -> None:
        kind = get_body(body)
        if not kind.lockstep:
            raise ValueError(f"body {body!r}: the environment needs a simulated body (kinematic, pybullet)")
        if actions not in ("wheels", "primitives"):
            raise ValueError(f"actions {actions!r}: choose 'wheels' or 'primitives'")
        if not all(1 <= side <= MAX_SIDE for side in size):
            raise ValueError(f"size {size}: each side is 1..{MAX_SIDE}")
        self._files = [Path(maze)] if isinstance(maze, (str, Path)) else [Path(p) for p in maze or ()]
        for path in self._files:
            load_maze(path, allow_loops=True)  # a bad file is refused now, in one line
        self._size = size
        self._kind = kind
        self._primitives = actions == "primitives"
        self._base_config = config or ControllerConfig()
        self._noise_sigma_m = noise_sigma_m
        self._corridor_m, self._wall_m = corridor_m, wall_m
        self._max_robot_time_s = max_robot_time_s
        model = FREENOVE_4WD
        self._model = model
        top = model.sensor_max_m
        self._obs_low = np.array([OPEN, OPEN, OPEN, -360.0, 0.0])
        self._obs_high = np.array([top, top, top, 360.0, 1.0])
        self.observation_space = spaces.Box(low=self._obs_low, high=self._obs_high, dtype=np.float64)
        self.action_space: spaces.Space[Any] = (
            spaces.Discrete(len(ACTIONS)) if self._primitives
            else spaces.Box(low=-MAX_WHEEL_RAD_S, high=MAX_WHEEL_RAD_S, shape=(2,), dtype=np.float64))
        self.world: World | None = None
        self.config = self._base_config
        self._core: BodyCore | None = None

    # --- gymnasium ----------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Observation, dict[str, Any]]:
        super().reset(seed=seed)
        maze = self._pick_maze((options or {}).get("maze"))
        self.world = world = build_world(maze, corridor_m=self._corridor_m, wall_m=self._wall_m)
        self.config = for_maze(self._base_config, world)
        self._budget_s = self._max_robot_time_s or robot_time_budget_s(world=world, config=self.config)
        if self._core is not None:
            self._core.close()
        self._core = self._kind.make(world=world, noise_sigma_m=self._noise_sigma_m,
                                     seed=int(self.np_random.integers(2**31)))
        self._delayed = DelayedWheels(core=self._core)
        self._seq = 0
        self._gate = False
        self._failure: str | None = None
        self.performed = Performed()
        self.rotations = 0
        self.balance_events = 0
        raw = frame_of(self._core, 0)
        self._gate = raw.gate
        if self._primitives:
            self._guard = SensorGuard(model=self._model, pitch_m=self.config.cell_pitch_m,
                                      side_cells=max(self.config.maze_cells) or MAX_SIDE)
            self._latency = LatencyPredictor(model=self._model)
            self._motion = Motion(model=self._model, config=self.config, frame=self._screen(raw))
            return self._observe(self._motion.frame), self._info()
        return self._observe(raw), self._info()

    def step(self, action: Any) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._core is None:
            raise RuntimeError("step() before reset()")
        t0_s, contacts0 = self._core.time_s, self._contacts()
        if self._primitives:
            obs = self._observe(self._perform(pair_of(int(action))))
        else:
            left, right = np.clip(np.asarray(action, dtype=np.float64), -MAX_WHEEL_RAD_S, MAX_WHEEL_RAD_S)
            self._delayed.step((float(left), float(right)))
            self._seq += 1
            raw = frame_of(self._core, self._seq)
            self._gate = self._gate or raw.gate
            obs = self._observe(raw)
        reward = (GOAL_REWARD if self._gate else 0.0) - TIME_PENALTY_PER_S * (self._core.time_s - t0_s) \
            - CONTACT_PENALTY * (self._contacts() - contacts0)
        terminated = self._gate or self._failure is not None
        truncated = not terminated and self._core.time_s >= self._budget_s
        return obs, reward, terminated, truncated, self._info()

    def close(self) -> None:
        if self._core is not None:
            self._core.close()
            self._core = None

    # --- the episode --------------------------------------------------------------------

    def _pick_maze(self, chosen: str | Path | None) -> Maze:
        if chosen is not None:
            return load_maze(chosen, allow_loops=True)
        if self._files:
            return load_maze(self._files[int(self.np_random.integers(len(self._files)))], allow_loops=True)
        width, height = self._size
        return generate_maze(width=width, height=height, seed=int(self.np_random.integers(2**31)))

    def _contacts(self) -> int:
        truth = self._core.truth() if self._core is not None else None
        return 0 if truth is None else truth.contacts

    def _distance_m(self) -> float:
        truth = self._core.truth() if self._core is not None else None
        return 0.0 if truth is None else truth.distance_m

    def _observe(self, frame: Frame) -> Observation:
        obs = observation_of(frame)
        return np.clip(obs, self._obs_low, self._obs_high)

    def _info(self) -> dict[str, Any]:
        assert self._core is not None and self.world is not None
        info: dict[str, Any] = {"maze": self.world.maze.name, "t_s": self._core.time_s, "solved": self._gate,
                                "failure": self._failure, "contacts": self._contacts(),
                                "distance_m": self._distance_m()}
        if self._primitives:
            info.update(trajectory=list(self.performed.trajectory),
                        performed_com_actions=list(self.performed.com_actions),
                        rotations=self.rotations, balance_events=self.balance_events)
        return info

    def _screen(self, raw: Frame) -> Frame:
        """What the controller's algorithm sees of a sensed frame (actors.controller.base)."""
        return self._latency.predict(self._guard.check(raw))

    def _answer(self, wheels: Wheels) -> Frame:
        """The answer to the current frame acts from the next period; the next frame, screened."""
        assert self._core is not None
        self._guard.commanded(self._latency.acting)
        self._latency.answered(self._seq, wheels)
        self._delayed.step(wheels)
        self._seq += 1
        raw = frame_of(self._core, self._seq)
        self._gate = self._gate or raw.gate
        return self._screen(raw)

    def _drive(self, primitive: Generator[Wheels, Frame, Any]) -> Any:
        """Run a primitive to its end, one frame at a time; its return value."""
        try:
            wheels = next(primitive)
            while True:
                wheels = primitive.send(self._answer(wheels))
        except StopIteration as done:
            return done.value

    def _perform(self, pair: Pair) -> Frame:
        """One decision pair performed as the controller performs it (actors.controller.core)."""
        motion = self._motion
        before = motion.frame
        self.performed.record(pair)
        try:
            if not self._drive(self._primitive(pair)):
                self._failure = f"max rotation attempts ({self.config.max_rot_attempts}) reached"
            if motion.frame is before:  # every decision takes at least one period
                self._drive(motion.tick(STOP))
        except ControllerFailure as exc:
            self._failure = str(exc)
        return motion.frame

    def _primitive(self, pair: Pair) -> Generator[Wheels, Frame, bool]:
        motion = self._motion
        command, compass = pair
        if command is Command.ROTATE and compass is not None:
            self.rotations += 1
            return (yield from motion.rotate_to(compass))
        if command is Command.BALANCE:
            self.balance_events += 1
            return (yield from motion.balance())
        if command is Command.RUN and compass is not None:
            yield from motion.run(compass)
        elif command is Command.GO_TO_JUNCTION and compass is not None:
            yield from motion.go_to_junction(compass)
        elif command is Command.STOP:
            yield from motion.stop()
        else:  # START
            yield from motion.tick(STOP)
        return True

