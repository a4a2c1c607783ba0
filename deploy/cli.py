"""The `swarm` command. Subcommands land with the launcher work (issue 7)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["demo"]:
        print("swarm demo: not yet (the launcher is still being built)")
        return 0
    print("usage: swarm {up,demo,sim,trace,fault,compose,router} ...  (not yet)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
