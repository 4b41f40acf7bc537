"""``python -m actors.controller.strategies``: the table of docs/strategies.md, from the registry."""

from __future__ import annotations

import sys

from actors.controller.strategies.registry import strategy_table


def main() -> int:
    sys.stdout.write(strategy_table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
