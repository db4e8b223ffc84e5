"""World speed benchmark: the same figures as `elevnav bench` (ORCA, env steps, lookahead).

Run: python benchmarks/world.py [--json OUT]
"""

import sys

from elevnav.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
