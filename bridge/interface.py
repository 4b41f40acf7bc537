"""``mp-interface``: the schema of every wire message, from bridge.messages (ros2 interface).

    mp-interface list                 every message, and the topics that carry each
    mp-interface show Frame           its fields: name, type, default and what it means
    mp-interface show control         a topic's name: the messages it carries

Nested messages (a Start's ControllerConfig, a TruthBatch's Truth) are shown indented under the
field that holds them. Nothing joins Zenoh. An unknown name is one line and exit status 2.
"""

from __future__ import annotations

import ast
import functools
import inspect
import sys
import typing
from collections.abc import Iterator

import msgspec

from bridge import messages as m
from bridge.keys import TOPICS
from bridge.prologue import parser as entry_parser
from bridge.prologue import refuse


@functools.cache
def field_docs() -> dict[tuple[str, str], str]:
    """(class name, field) -> the docstring written under the field in bridge.messages."""
    tree = ast.parse(inspect.getsource(m))
    docs: dict[tuple[str, str], str] = {}
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        for here, after in zip(node.body, node.body[1:]):
            if (isinstance(here, ast.AnnAssign) and isinstance(here.target, ast.Name) and isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
                docs[node.name, here.target.id] = " ".join(after.value.value.split())
    return docs


def _annotation(cls: type, name: str) -> str:
    for klass in cls.__mro__:
        text = getattr(klass, "__annotations__", {}).get(name)
        if text is not None:
            return str(text)
    return "?"


def _nested(hint: object) -> list[type[msgspec.Struct]]:
    """The Struct classes a field's type holds (itself, or inside list[...], a union...)."""
    if isinstance(hint, type) and issubclass(hint, msgspec.Struct):
        return [hint]
    return [cls for arg in typing.get_args(hint) for cls in _nested(arg)]


def schema_lines(cls: type[msgspec.Struct], indent: int = 0) -> Iterator[str]:
    """One line per field of cls (``name: type = default  # doc``), nested Structs indented."""
    pad = "    " * indent
    hints = typing.get_type_hints(cls)
    docs = field_docs()
    if indent == 0:
        summary = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        yield f"# {cls.__name__}: {summary}"
        config = cls.__struct_config__
        if config.tag is not None:
            yield f'{config.tag_field}: "{config.tag}"'
    for info in msgspec.structs.fields(cls):
        if info.default is not msgspec.NODEFAULT:
            default = f" = {msgspec.json.encode(info.default).decode()}"
        elif info.default_factory is not msgspec.NODEFAULT:
            default = f" = {msgspec.json.encode(info.default_factory()).decode()}"
        else:
            default = ""
        doc = next((docs[k.__name__, info.name] for k in cls.__mro__ if (k.__name__, info.name) in docs), "")
        if not doc and info.name == "v":
            doc = "schema version"
        yield f"{pad}{info.name}: {_annotation(cls, info.name)}{default}" + (f"  # {doc}" if doc else "")
        for inner in _nested(hints[info.name]):
            yield f"{pad}    # {inner.__name__}"
            yield from schema_lines(inner, indent + 1)


def carriers(cls: type[m.Message]) -> list[str]:
    """The topics (by name) that carry cls."""
    return [name for name, topic in TOPICS.items() if cls in topic.carries]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = entry_parser("mp-interface", __doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="every message and the topics that carry it")
    show = sub.add_parser("show", help="the fields of a message (or of the messages a topic carries)")
    show.add_argument("name", help="a message (Frame) or a topic name (frame, control)")
    args = parser.parse_args(argv)
    if args.command == "list":
        for cls in m.ALL_MESSAGES:
            where = {m.LogRecord: "log/<actor>", m.Heartbeat: "heartbeat/<actor>",
                     m.Truth: "inside TruthBatch"}.get(cls) or ", ".join(carriers(cls))
            print(f"{cls.__name__:<16} {where}".rstrip())
        return 0
    by_lower = {name.lower(): cls for name, cls in m.BY_NAME.items()}
    if args.name in TOPICS:
        kinds = list(TOPICS[args.name].carries)
    elif args.name.lower() in by_lower:
        kinds = [by_lower[args.name.lower()]]
    else:
        return refuse(f"no message or topic {args.name!r} (messages: {', '.join(m.BY_NAME)}; topics: "
                      f"{', '.join(TOPICS)})", prog=parser.prog)
    print("\n\n".join("\n".join(schema_lines(cls)) for cls in kinds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
