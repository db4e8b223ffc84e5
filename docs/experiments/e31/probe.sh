#!/usr/bin/env bash
# E31's probe: does a dearer discomfort in the world the lookahead predicts (on top of the
# collision price the -searched file's rule now carries) take the unshielded collisions of the
# paper-world file at 8 humans to <= 0.005? 300 probe cases (test seed 1), unshielded.
# Usage: probe.sh BASE SLOPE  (discomfort_base, discomfort_slope; the paper world's: -0.1 0.5)
#   -> docs/experiments/e31/probe-discomfort-BASE-SLOPE.json
set -euo pipefail
base=$1; slope=$2
elevnav evaluate models/navformer-beep-searched.zip --humans 8 --episodes 300 --seed 1 \
    --no-shield --model-set discomfort_base=$base --model-set discomfort_slope=$slope --quiet \
    --json docs/experiments/e31/probe-discomfort-$base-$slope.json
