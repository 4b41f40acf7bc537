"""What every command-line entry point starts with: its parser, and bad input said in one line.

A bad option, file or value is one line ``<prog>: <what is wrong>`` on stderr and exit status 2,
never a traceback. Only the standard library here: ``mp-maze`` and ``mp-draw`` use it without
loading Zenoh.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Mapping
from typing import NoReturn

_RUST_WHERE = re.compile(r"\s+at \S+\.rs:\d+\.?")
"""The Rust source locations Zenoh appends to its errors (noise to a user)."""


def parser(prog: str, doc: str | None) -> argparse.ArgumentParser:
    """The parser of an entry point whose help is its module docstring, laid out as written."""
    return argparse.ArgumentParser(prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)


def choices_help(described: Mapping[str, str], *, default: str | None = None) -> str:
    """``name (default): description; ...`` for an option's help, from a registry."""
    return "; ".join(f"{name}{' (default)' if name == default else ''}: {text.rstrip('.')}"
                     for name, text in described.items())


def one_line(text: object) -> str:
    """An error as one line for a user: white space folded, without Zenoh's Rust source locations."""
    return " ".join(_RUST_WHERE.sub("", str(text)).split()).rstrip(".")


def refuse(message: object, *, prog: str | None) -> int:
    """Say bad input on stderr (after ``<prog>: `` unless prog is None); returns 2, the exit
    status of bad input. The message is one line already (``one_line`` makes one of a foreign error)."""
    print(message if prog is None else f"{prog}: {message}", file=sys.stderr)
    return 2


def fail(prog: str, message: object) -> NoReturn:
    """``refuse``, then exit: for bad input found below an entry point's main()."""
    raise SystemExit(refuse(message, prog=prog))
