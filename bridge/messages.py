"""Every message MetalPhoenix puts on the wire, and its JSON encoding.

Messages are frozen msgspec Structs tagged with their class name; each carries the schema
version ``v`` so that a peer rejects a message from a newer (or older) schema with a clear error
rather than misreading it. The Zenoh encoding of a payload is ``application/json;<MessageName>``,
so a stock Zenoh subscriber prints readable JSON and tools can decode without knowing the key.
"""

from __future__ import annotations

from typing import Literal, TypeAlias, TypeVar, Union, cast

import msgspec

from world import dimensions
from world.enums import Mode, Position, State

SCHEMA_VERSION = 1
"""Bump on any change that is not a pure addition of an optional trailing field."""

MAX_PAYLOAD_BYTES = 4 * 1024 * 1024
"""The largest payload ``decode`` parses; a larger one is refused unread. Messages are small JSON
(a frame is 130 bytes; the largest, the RunResult or TreeSnapshot of a 64 x 64 maze, stays under
1 MiB), so this only stops a peer from making every subscriber parse megabytes of junk."""


class SchemaError(ValueError):
    """A payload that is not a valid message of the expected type and schema version."""


class Message(msgspec.Struct, frozen=True, tag=True, kw_only=True, forbid_unknown_fields=False):
    """Base of every wire message: tagged with its class name, versioned by ``v``."""

    v: int = SCHEMA_VERSION


# --- body <-> controller -----------------------------------------------------------------


class Frame(Message, frozen=True):
    """One sensor frame from a body: the three proximity readings, yaw and the gate.

    Distances are metres inside the sensor window, None outside it ("open, no wall").
    ``t_s`` is robot time (simulated or on-board clock), the controller's only clock.
    """

    seq: int
    t_s: float
    front_m: float | None
    left_m: float | None
    right_m: float | None
    yaw_deg: float
    gate: bool = False
    run: int = 0
    """The run of a warm robot this frame belongs to (NewRun.run; 0: the body's first world)."""
    acting_seq: int | None = None
    """A real-time body: the frame whose answer the wheels follow from this frame on (its
    ``WheelCommand.seq``), ``NO_COMMAND`` when they are stopped for want of a fresh command.
    None (lockstep): the answer to the previous frame, always."""


NO_COMMAND = -1
"""Frame.acting_seq of a body that stopped its wheels: no fresh command came."""


class WheelCommand(Message, frozen=True):
    """Wheel speeds (rad/s) answering frame ``seq``: left pair and right pair (skid-steer)."""

    seq: int
    left_rad_s: float
    right_rad_s: float


class Truth(Message, frozen=True):
    """Simulator ground truth for inspection and results only; controllers never read it."""

    seq: int
    t_s: float
    x_m: float
    y_m: float
    yaw_deg: float
    distance_m: float
    contacts: int
    """Number of distinct contact events between the robot and a wall so far."""
    in_contact: bool


class TruthBatch(Message, frozen=True):
    """The ground truth of consecutive frames, oldest first, as the body publishes it.

    A lockstep body runs a thousand frames a second: it sends their truths together, at most
    every ``TRUTH_BATCH_S`` of wall time and at once when the controller stops answering; a
    real-time body sends each frame's truth as it comes (a batch of one).
    """

    truths: list[Truth]
    run: int = 0
    """The run these truths belong to (as Frame.run)."""


# --- controller -> world -----------------------------------------------------------------

CommandPair: TypeAlias = tuple[str, str | None]
"""A decision [Command, Compass] by names, e.g. ("ROTATE", "WEST") or ("STOP", None)."""


class Decision(Message, frozen=True):
    """One Sense-Think-Act cycle's decision, published when it changes.

    A controller decides every cycle, but most cycles repeat the last decision: the controller
    actor publishes a decision only when a field other than ``seq``, ``t_s`` and ``cycle``
    differs from the last one it published, so ``seq`` is the frame from which it holds.
    """

    seq: int
    t_s: float
    mode: Mode
    state: State
    position: Position
    """Mode, state and position go on the wire as their names (world.enums: StrEnum values)."""
    candidates: list[CommandPair]
    chosen: CommandPair
    node: str
    cycle: int = 0
    """The controller's Sense-Think-Act cycles so far (RunResult.cycles at the end)."""


class TreeSnapshot(Message, frozen=True):
    """The exploration tree in the report's build_tree_dict format, sent when it changes, with
    the run's progress so far (what a RunResult holds), for a run that ends without one."""

    seq: int
    t_s: float
    tree_dict: dict[str, dict[str, str]]
    number_of_nodes: int
    number_of_dead_end: int
    current: str
    trajectory: list[str] = []
    performed_com_actions: list[CommandPair] = []
    rotations: int = 0
    balance_events: int = 0
    cycles: int = 0


class RunResult(Message, frozen=True):
    """The controller's end of a run: solved or the failure reason, and what it performed."""

    solved: bool
    failure: str | None
    t_s: float
    number_of_nodes: int
    number_of_dead_end: int
    tree_dict: dict[str, dict[str, str]]
    trajectory: list[str]
    performed_com_actions: list[CommandPair]
    rotations: int
    balance_events: int
    cycles: int
    cell_map: dict[str, list[list[int | str]]] | None = None
    """Cell-map strategies: the sensed map at the end (CellMap.to_dict); None for the others."""


class CellMapSnapshot(Message, frozen=True):
    """The cell map of a cell-map strategy (Trémaux, flood fill...), sent when it changes.

    Cells are (column, row) from the south-west; each sensed side appears once, as the N or E side
    of its south or west cell; a side in neither list is unknown."""

    seq: int
    t_s: float
    cell: tuple[int, int]
    """Where the robot is by dead reckoning."""
    heading: str
    visited: list[list[int]]
    walls: list[list[int | str]]
    openings: list[list[int | str]]


# --- agent -> controller (a tagged union of commands) ------------------------------------


class ControllerConfig(msgspec.Struct, frozen=True, kw_only=True):
    """The controller's parameters (SPEC §8 [ROBOT]); validated by the agent's config loader."""

    speed: float = 8.0
    rot_speed: float = 2.0
    safe_dist: float = 0.20
    safe_side_dist: float = 0.12
    max_rot_attempts: int = 20
    priority_list: list[str] = msgspec.field(
        default_factory=lambda: ["NORTH", "WEST", "EAST", "SOUTH"]
    )
    intelligence: Literal["low", "mid", "high"] = "low"
    auto_balancing: bool = True
    seed: int = 0
    junction_distance_m: float = dimensions.JUNCTION_DISTANCE_M
    """Half the corridor width: how far past a side opening the junction centre lies."""
    time_budget_s: float = 3600.0
    """Robot-time budget; exceeding it ends the run cleanly as a failure."""
    route: list[str] = msgspec.field(default_factory=list)
    """Intelligence high: the compass actions of a known root -> FINAL branch (empty: explore)."""
    strategy: str = "tree"
    """A registered strategy's name (actors.controller.strategies; tree: the report's algorithm),
    or ``package.module:Class`` of a Strategy importable from the Python path: the agent's
    configuration refuses any other, and so does the controller at Start."""
    cell_pitch_m: float = dimensions.CELL_PITCH_M
    """Corridor plus wall: the distance between cell centres, for dead reckoning on the cell grid."""
    start_cell: tuple[int, int] = (0, 0)
    """The start cell in maze coordinates (column, row from the south-west)."""
    goal_cells: list[tuple[int, int]] = msgspec.field(default_factory=list)
    """Micromouse goal cells (floodfill knows them, as contest rules allow); empty: unknown."""
    maze_cells: tuple[int, int] = (0, 0)
    """The maze's (width, height) in cells, which bounds how far the robot can drive straight;
    (0, 0): unknown (the largest maze a file may hold is assumed)."""
    beam_half_angle_deg: float = 0.0
    """Half-angle of the side rangers' beam (0: a ray): a side opening is seen that much late."""
    confirm_frames: int = 1
    """Frames in a row a ranger must read open before the controller believes it (1: at once)."""
    wall_heading: bool = False
    """Correct the yaw from the side walls while driving (actors.controller.heading): for a gyro
    whose yaw wanders; off, the yaw is taken as read."""
    wheel_trim: bool = False
    """Learn the yaw rate the wheels' unequal gains pull by while driving, and steer it off
    (actors.controller.motion): for motors of spread gains; off, proportional steering alone."""


class Start(Message, frozen=True):
    """Begin exploring with this configuration."""

    config: ControllerConfig
    run_id: str
    run: int = 0
    """The run whose frames to answer (Frame.run); frames of any other run are not this run's."""


class Configure(Message, frozen=True):
    """Hot reload: apply this configuration from the next cycle on."""

    config: ControllerConfig


class Abort(Message, frozen=True):
    """End the run now, as a failure with this reason (motors stop)."""

    reason: str


AgentCommand: TypeAlias = Union[Start, Configure, Abort]


# --- launch -> actors: the runs of a warm robot (metalphoenix.Robot) ---------------------


class NewRun(Message, frozen=True):
    """The next run of a robot whose actors stay up: the body loads this world (its frames then
    carry ``run``), the agent explores it as launch's options say and writes the results to
    ``out``, the logger writes to ``log_folder``. Only the robot's launch sends it."""

    run: int
    """1, 2, ...: increasing, so a frame or truth of an earlier world is told apart."""
    out: str
    config: str
    """The config file (absolute) the agent reads, then the overrides."""
    maze_file: str
    corridor_m: float
    wall_m: float
    store: str
    log_folder: str
    overrides: dict[str, str] = {}
    """launch.py option (priority, speed, intelligence, seed, strategy) -> its text."""
    noise_sigma_m: float = 0.0
    seed: int = 0
    """The body's noise seed."""
    faults: list[str] = []
    """launch.py --fault specs for a simulated body."""
    realism: str = "ideal"
    """The simulated body's realism profile (actors.body.realism), as written."""
    draw: bool = True
    """Draw tree.png and trajectory.png (after RunDone, while the next run goes on)."""


class RunDone(Message, frozen=True):
    """The agent has written the results of a NewRun (run.json in ``out``)."""

    run: int
    out: str
    solved: bool


# --- runtime -----------------------------------------------------------------------------


class LogRecord(Message, frozen=True):
    """One log line of a component, published by its logging handler to the logger actor."""

    component: str
    level: int
    levelname: str
    time_s: float
    """Wall-clock seconds since the epoch (the line's [HH:MM:SS])."""
    message: str
    seq: int = 0
    """Per-component sequence number, so that the logger can count what it received."""
    robot_time_s: float | None = None
    """The component's robot time when the line was logged (None: it has none yet)."""


class LogSeverity(Message, frozen=True):
    """Hot reload of the log severity (SPEC §9): every actor applies it at once."""

    severity: Literal["none", "low", "mid", "high"]


class Heartbeat(Message, frozen=True):
    """Published by every actor's event loop; a stalled loop stops its heartbeat."""

    actor: str
    seq: int
    period_s: float


ALL_MESSAGES: tuple[type[Message], ...] = (
    Frame,
    WheelCommand,
    Truth,
    TruthBatch,
    Decision,
    TreeSnapshot,
    RunResult,
    CellMapSnapshot,
    Start,
    Configure,
    Abort,
    NewRun,
    RunDone,
    LogRecord,
    LogSeverity,
    Heartbeat,
)
BY_NAME: dict[str, type[Message]] = {cls.__name__: cls for cls in ALL_MESSAGES}

_ENCODER = msgspec.json.Encoder()
_DECODERS: dict[object, msgspec.json.Decoder[object]] = {}
_ANY = Union[ALL_MESSAGES]  # type: ignore[valid-type]  # a Union of a tuple built at run time


def encode(msg: Message) -> bytes:
    """JSON bytes of a message (the encoder is shared and reused)."""
    return _ENCODER.encode(msg)


def encoding_of(msg_type: type[Message]) -> str:
    """The Zenoh encoding string of a message type: ``application/json;<Name>``."""
    return f"application/json;{msg_type.__name__}"


def _decoder(msg_type: object) -> msgspec.json.Decoder[object]:
    dec = _DECODERS.get(msg_type)
    if dec is None:
        dec = _DECODERS[msg_type] = msgspec.json.Decoder(msg_type)
    return dec


M = TypeVar("M", bound=Message)


def decode(payload: bytes, msg_type: object = _ANY) -> Message:
    """Decode and validate a payload as msg_type (a Message class or a Union of them).

    Raises SchemaError with a one-line reason on anything that is not a valid message: a payload
    over MAX_PAYLOAD_BYTES (refused before it is parsed), malformed JSON or UTF-8, nesting too
    deep for the parser, a wrong type or a wrong schema version. No other exception escapes, so
    a subscriber's thread survives whatever a peer puts on its key.
    """
    return _decode(payload, _decoder(msg_type))


def decode_as(payload: bytes, kinds: tuple[type[M], ...]) -> M:
    """``decode`` as one of kinds (a Message class, or the members of a union such as AgentCommand)."""
    dec = _DECODERS.get(kinds)
    if dec is None:
        dec = _DECODERS[kinds] = msgspec.json.Decoder(kinds[0] if len(kinds) == 1 else Union[kinds])
    return cast(M, _decode(payload, dec))  # the decoder has validated it as one of kinds


def _decode(payload: bytes, decoder: msgspec.json.Decoder[object]) -> Message:
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise SchemaError(f"payload too large: {len(payload)} bytes (at most {MAX_PAYLOAD_BYTES})")
    try:
        msg = cast(Message, decoder.decode(payload))  # every decoder here is of Message types
    except msgspec.ValidationError as exc:
        version = _peek_version(payload)
        if version is not None and version != SCHEMA_VERSION:
            raise SchemaError(
                f"schema version {version} on the wire, this peer speaks {SCHEMA_VERSION}"
            ) from None
        raise SchemaError(f"invalid message: {exc}") from None
    except msgspec.DecodeError as exc:
        raise SchemaError(f"malformed JSON: {exc}") from None
    except RecursionError:
        raise SchemaError("nested too deep: the parser's recursion limit was reached") from None
    except Exception as exc:  # msgspec documents no other error; a peer must not find one
        raise SchemaError(f"undecodable payload: {type(exc).__name__}: {exc}") from None
    if msg.v != SCHEMA_VERSION:
        raise SchemaError(
            f"{type(msg).__name__} has schema version {msg.v}, this peer speaks {SCHEMA_VERSION}"
        )
    return msg


class _Versioned(msgspec.Struct, forbid_unknown_fields=False):
    """Only the schema version of a payload: what a peer of another schema still tells us."""

    v: object = None


_VERSION_DECODER = msgspec.json.Decoder(_Versioned)


def _peek_version(payload: bytes) -> int | None:
    """The integer ``v`` of a JSON object payload, or None (not an object, no ``v``, unparsable)."""
    try:
        version = _VERSION_DECODER.decode(payload).v
    except Exception:  # malformed, not an object, nested too deep: there is no version to tell
        return None
    return version if isinstance(version, int) and not isinstance(version, bool) else None


def decode_any(payload: bytes, encoding: str | None = None) -> Message:
    """Decode a payload of any known message, using the encoding's schema name if given."""
    if encoding and ";" in encoding:
        name = encoding.split(";", 1)[1]
        if name in BY_NAME:
            return decode(payload, BY_NAME[name])
    return decode(payload)
