#!/usr/bin/env bash
# E33's probe: does depth keep paying by the door? The shipped navformer-beep-deep file's rule
# (the observed crowd, margin 0.05, the price) DEPTH steps deep over the 4 best actions, the
# crowd by the door at 8 humans, 300 probe cases of test seed 1 (not the development cases).
# Usage: probe.sh DEPTH  -> docs/experiments/e33/probe-door-depthDEPTH.json
set -euo pipefail
depth=$1
elevnav evaluate models/navformer-beep-deep.zip --humans 8 --set placement=door --episodes 300 \
    --seed 1 --lookahead "$depth" --beam 4 --quiet --json docs/experiments/e33/probe-door-depth$depth.json
