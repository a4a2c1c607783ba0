"""python -m robot_agent.learning lazyq|vqql|show ...: the same CLI as `swarm train` (_cli.py)."""

import sys

from ._cli import main

if __name__ == "__main__":
    sys.exit(main())
