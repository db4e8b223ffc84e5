"""Training cost benchmark: the same figures as `elevnav bench --train` (RL episodes/s, SGD
steps/s and GFLOP/s, one decision's latency, the projected schedule).

Run: python benchmarks/train.py
"""

import sys

from elevnav.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--train", *sys.argv[1:]]))
