#!/usr/bin/env bash
# E29: the shipped -searched files deciding through a Navigator that may also predict the
# people as social-force walkers who see the robot (--candidate-crowd), choosing online the
# crowd model that predicted the last steps best; in the nominal crowd and issue 32's held-out
# crowds (docs/experiments/e27/heldout.sh's, which runs it), 1000 development cases (test
# seed 0), the metric file at 4 people, the paper-world file at 8.
# Usage: run.sh WORLD CONDITION  (WORLD: metric | paper; CONDITION: nominal or heldout.sh's)
#   -> docs/experiments/e29/WORLD-CONDITION.json
set -euo pipefail
exec "$(dirname "$0")/../e27/heldout.sh" "$1" "$2" "docs/experiments/e29/$1-$2.json" \
    --candidate-crowd human_motion=social-force,robot_visible=true
