"""The live console status of a run, shown by launch.py.

On a terminal: one line that updates in place (rich) with robot time, real-time factor, nodes,
dead ends, mode and current node, with the key log events (INFO and above) printed above it.
Elsewhere (a pipe, CI): a plain status line on stderr every ``PLAIN_PERIOD_S``.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TYPE_CHECKING

from bridge import messages as m
from bridge.keys import Keys, Topics
from bridge.session import Session
from bridge.subscriber import Latest, Subscription
from actors.logger.format import format_line

if TYPE_CHECKING:
    from rich.live import Live

PLAIN_PERIOD_S = 5.0


class LiveStatus:
    """Subscribes to a robot's decisions, tree and logs and renders the status line."""

    def __init__(self, *, keys: Keys, tty: bool | None = None) -> None:
        self.keys = keys
        self.tty = sys.stderr.isatty() if tty is None else tty
        self._lock = threading.Lock()
        self._decision: m.Decision | None = None
        self._tree: m.TreeSnapshot | None = None
        self._first_wall: float | None = None
        self._robot_s = 0.0
        """The newest robot time heard (decision or ground truth)."""
        self._subs: list[Latest[m.Decision] | Latest[m.TreeSnapshot] | Latest[m.TruthBatch] | Subscription[m.LogRecord]] = []
        self._decisions: Latest[m.Decision] | None = None
        self._trees: Latest[m.TreeSnapshot] | None = None
        self._truths: Latest[m.TruthBatch] | None = None
        self._live: Live | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def attach(self, session: Session) -> None:
        """Start listening on session and rendering."""
        # Only the newest of each is shown, read when the line is drawn (a lockstep run can change
        # its decision hundreds of times a second; no Python runs for them).
        self._decisions = Latest(session=session, keys=self.keys, topic=Topics.DECISION)
        self._trees = Latest(session=session, keys=self.keys, topic=Topics.TREE)
        # Decisions change only now and then: the robot time comes from the newest ground truth
        # too (20 batches a second), where the body sends any.
        self._truths = Latest(session=session, keys=self.keys, topic=Topics.TRUTH)
        self._subs = [self._decisions, self._trees, self._truths]
        if self.tty:
            from rich.console import Console
            from rich.live import Live

            self._subs.append(Subscription(session=session, key=self.keys.logs, kinds=(m.LogRecord,), handler=self._on_log))
            self._live = Live(self.line(), console=Console(stderr=True), refresh_per_second=4, transient=True)
            self._live.start()
        self._thread = threading.Thread(target=self._render, name="live-status", daemon=True)
        self._thread.start()

    def detach(self) -> None:
        """Stop rendering and listening (the final line is left to launch's summary)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
        for sub in self._subs:
            sub.undeclare()
        if self._live is not None:
            self._live.stop()

    def _take_newest(self) -> None:
        """The newest decision and tree that came since the last call, if any."""
        if self._decisions is None or self._trees is None or self._truths is None:
            return
        decision, tree, truths = self._decisions.take(), self._trees.take(), self._truths.take()
        with self._lock:
            if truths is not None and truths.truths:
                self._robot_s = max(self._robot_s, truths.truths[-1].t_s)
            if decision is not None:
                if self._first_wall is None:
                    self._first_wall = time.monotonic()
                self._decision = decision
                self._robot_s = max(self._robot_s, decision.t_s)
            if tree is not None:
                self._tree = tree

    def _on_log(self, rec: m.LogRecord) -> None:
        if rec.level >= 20 and self._live is not None:
            self._live.console.print(format_line(rec), markup=False, highlight=False)

    def line(self) -> str:
        """The status line as it stands."""
        with self._lock:
            d, tree, first, robot_s = self._decision, self._tree, self._first_wall, self._robot_s
        if d is None:
            return "waiting for the first decision..."
        wall = time.monotonic() - first if first is not None else 0.0
        rtf = robot_s / wall if wall > 0 else 0.0
        nodes = tree.number_of_nodes if tree else 1
        dead = tree.number_of_dead_end if tree else 0
        return (f"robot time {robot_s:7.1f} s  x{rtf:5.1f} real time  nodes {nodes:3d}  dead ends {dead:2d}  "
                f"{d.mode:<9} {d.state:<9} {d.position:<8} node {d.node}")

    def _render(self) -> None:
        next_plain = time.monotonic() + PLAIN_PERIOD_S
        while not self._stop.wait(0.25):
            self._take_newest()
            if self._live is not None:
                self._live.update(self.line())
            elif time.monotonic() >= next_plain and self._decision is not None:
                print(self.line(), file=sys.stderr, flush=True)
                next_plain += PLAIN_PERIOD_S

