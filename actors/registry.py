"""Classes registered by name when they are defined: the body kinds and the strategies.

A registry is a dict of name -> class, filled from a base class's ``__init_subclass__``: a
subclass that sets ``name`` is registered (one that does not is a base of others), its
docstring's first paragraph becoming its ``description``.
"""

from __future__ import annotations

import re
from typing import Any

NAME = re.compile(r"[a-z][a-z0-9_]*")
"""A registered name: what a command-line option and a config value say."""


def register(cls: Any, registry: dict[str, Any], *, what: str) -> None:
    """Add cls to registry under cls.name if it sets one; TypeError (one line) naming the class
    if its name is malformed or taken, or it has no docstring. Defining the same class again (a
    module imported again) replaces it."""
    if "name" not in cls.__dict__:
        return
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not isinstance(cls.name, str) or not NAME.fullmatch(cls.name):
        raise TypeError(f"{what} {where}: name {cls.name!r} must be lower-case letters, digits or '_'")
    summary = (cls.__doc__ or "").strip().split("\n\n")[0]
    if not summary:
        raise TypeError(f"{what} {where}: needs a docstring (its first paragraph describes it)")
    known = registry.get(cls.name)
    if known is not None and f"{known.__module__}.{known.__qualname__}" != where:
        raise TypeError(f"{what} {cls.name!r} is defined twice: {known.__module__} and {cls.__module__}")
    cls.description = " ".join(summary.split())
    registry[cls.name] = cls
