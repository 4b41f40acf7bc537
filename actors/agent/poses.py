"""The body's ground truth as the agent keeps it, for the results and trajectory.png.

Every pose goes into the trajectory; each node of the tree is drawn where it was sensed: at
the truth of the frame of its SENSING decision. Truths come in batches (``TruthBatch``) and
decisions one by one, on two keys, so a decision may arrive before the truth of its frame:
it waits for it here.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

from bridge.messages import Decision, Truth
from world.enums import State

RECENT_FRAMES = 4096
"""How many of the newest truths are kept by frame for decisions that come after them."""


class PoseLog:
    """Poses of the run and the pose of each sensed node."""

    def __init__(self, *, recent_frames: int = RECENT_FRAMES) -> None:
        self.newest: Truth | None = None
        """The truth of the newest frame (distance travelled, wall contacts, last pose)."""
        self.poses: list[tuple[float, float, float]] = []
        """(t_s, x_m, y_m) of every frame, in order."""
        self.node_xy: dict[str, tuple[float, float]] = {}
        """Where each node was sensed."""
        self._recent_frames = recent_frames
        self._recent: dict[int, Truth] = {}
        self._waiting: deque[tuple[str, int]] = deque()
        """(node, seq) of SENSING decisions whose frame's truth has not come yet, oldest first."""
        self._node_before = "root"
        self._finished = False

    def add_truths(self, truths: Iterable[Truth]) -> None:
        """Take the truths of consecutive frames, oldest first (none after ``finish``)."""
        if self._finished:
            return
        for truth in truths:
            self.newest = truth
            self.poses.append((truth.t_s, truth.x_m, truth.y_m))
            self._recent[truth.seq] = truth
            self._recent.pop(truth.seq - self._recent_frames, None)
            while self._waiting and self._waiting[0][1] <= truth.seq:
                self._place(self._waiting.popleft()[0], truth)

    def truth_at(self, seq: int) -> Truth | None:
        """The truth of frame seq, if it came and is among the recent ones."""
        return self._recent.get(seq)

    def add_decision(self, decision: Decision) -> None:
        """Take a decision; a SENSING one places the node current before it (the tree's update
        in that cycle makes the next one current). None after ``finish``."""
        if self._finished:
            return
        if decision.state == State.SENSING:
            truth = self._recent.get(decision.seq)
            if truth is not None:
                self._place(self._node_before, truth)
            elif self.newest is not None and self.newest.seq > decision.seq:  # that truth was lost
                self._place(self._node_before, self.newest)
            else:
                self._waiting.append((self._node_before, decision.seq))
        self._node_before = decision.node

    def finish(self, *, until_t_s: float | None = None) -> None:
        """The run is over (at robot time until_t_s, its result's): forget the frames after it,
        place the nodes whose frame's truth never came at the newest pose, and take nothing more.

        A lockstep body has sensed the frame after the result's before it learns the run is
        over, and a real-time body keeps sending while the results are written: whether such a
        truth arrived in time must not change the distance or the trajectory.
        """
        self._finished = True
        if until_t_s is not None:
            while self.poses and self.poses[-1][0] > until_t_s:
                self.poses.pop()
            kept = [truth for truth in self._recent.values() if truth.t_s <= until_t_s]
            if kept:
                self.newest = max(kept, key=lambda truth: truth.seq)
        if self.newest is not None:
            while self._waiting:
                self._place(self._waiting.popleft()[0], self.newest)

    def _place(self, node: str, truth: Truth) -> None:
        self.node_xy.setdefault(node, (truth.x_m, truth.y_m))
