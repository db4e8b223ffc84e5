#!/usr/bin/env bash
# E29: the shipped -searched files deciding through a Navigator that may also predict the
# people as social-force walkers who see the robot (--candidate-crowd), choosing online the
# crowd model that predicted the last steps best; in the nominal crowd and issue 32's held-out
# crowds (docs/experiments/e27/heldout.sh's), 1000 development cases (test seed 0), the metric
# file at 4 people, the paper-world file at 8.
# Usage: run.sh WORLD CONDITION  (WORLD: metric | paper; CONDITION: nominal or heldout.sh's)
#   -> docs/experiments/e29/WORLD-CONDITION.json
set -euo pipefail
world=$1; condition=$2
case $world in
  metric) m=models/metric/navformer-beep-searched.zip; n=4 ;;
  paper) m=models/navformer-beep-searched.zip; n=8 ;;
  *) echo "unknown world $world" >&2; exit 2 ;;
esac
case $condition in
  nominal) flags=() ;;
  visible) flags=(--set robot_visible=true) ;;
  compliance-0.5) flags=(--set compliance=0.5) ;;
  delay-1s) flags=(--set reaction_delay=1.0) ;;
  social-force) flags=(--set human_motion=social-force --set robot_visible=true) ;;
  door-turn) flags=(--set door_turn=0.5) ;;
  noisy) flags=(--sense noisy) ;;
  noisy-tracked) flags=(--sense noisy-tracked) ;;
  *) echo "unknown condition $condition" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --humans $n --episodes 1000 --seed 0 "${flags[@]}" --quiet \
    --candidate-crowd human_motion=social-force,robot_visible=true \
    --json docs/experiments/e29/$world-$condition.json
