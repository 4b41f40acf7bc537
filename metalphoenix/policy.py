"""The report's policy as an agent of ``MetalPhoenix/Maze-v0`` with discrete actions.

``ReportPolicy.act(observation)`` is one cycle of the controller's algorithm (SPEC §5-§6): the
control policy's candidates, the decision-making policy's choice by the priority list, the tree
updated when sensing; it answers the chosen pair as a discrete action. Driving the environment
with it explores a maze as the controller does, and builds the same tree.
"""

from __future__ import annotations

from collections.abc import Sequence

from actors.controller.policy import DecisionMaker, Status, control_policy
from actors.controller.tree import Tree
from bridge.messages import ControllerConfig
from world.enums import Command, Compass, Mode, Position, State
from metalphoenix.primitives import Observation, action_of, frame_of_observation


class ReportPolicy:
    """The report's tree search, one discrete action per observation."""

    def __init__(self, *, config: ControllerConfig | None = None, priority: Sequence[str] | None = None) -> None:
        config = config or ControllerConfig()
        self.config = config
        self.priority = [Compass.parse(name) for name in (priority or config.priority_list)]
        self.reset()

    def reset(self) -> None:
        """A new episode: a fresh tree and status."""
        self.tree = Tree()
        self.status = Status()
        self._decider = DecisionMaker(seed=self.config.seed)

    def act(self, observation: Observation) -> int:
        """The discrete action of this cycle; ControllerFailure on the report's dead ends
        (stuck at the start, maze fully explored)."""
        frame = frame_of_observation(observation)
        status = self.status
        actions, candidates = control_policy(status, frame, self.tree, self.config)
        sensing = status.state is State.SENSING
        chosen = self._decider.decide(candidates, priority=self.priority, intelligence=self.config.intelligence,
                                      sensing=sensing)
        if sensing:
            if status.mode is Mode.EXPLORING:
                self.tree.update_exploring(actions, chosen[1], Compass.nearest(frame.yaw_deg))
            else:
                self.tree.update_escaping(chosen[1])
        command = chosen[0]
        if command is Command.RUN:
            status.state = State.RUNNING
        elif command is Command.STOP:
            status.state = State.STOPPED
        elif command is Command.GO_TO_JUNCTION:
            status.state, status.position = State.SENSING, Position.JUNCTION
        elif command is Command.ROTATE and status.state is not State.STARTING:
            status.state = State.ROTATING
        return action_of(chosen)

    def finish(self) -> dict[str, dict[str, str]]:
        """The exit is reached: the current node becomes FINAL; the tree in the report's format."""
        self.tree.finalize()
        return self.tree.build_tree_dict()
