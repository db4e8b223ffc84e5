#!/usr/bin/env bash
# E27's shipped -searched files in issue 32's held-out crowds (experiments/robot_conditions.py's
# CONDITIONS), each by its file's rule: the metric file at 4 people, the paper-world file at 8;
# 1000 development cases (test seed 0), uniform.
# Usage: heldout.sh WORLD CONDITION [OUT [FLAG ...]]  (WORLD: metric | paper; CONDITION:
#   nominal or a held-out crowd below; FLAGs go to elevnav evaluate as they are)
#   -> OUT (default docs/experiments/e27/heldout-WORLD-CONDITION.json)
set -euo pipefail
world=$1; condition=$2; out=${3:-docs/experiments/e27/heldout-$world-$condition.json}
shift $(( $# < 3 ? $# : 3 ))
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
  lidar) flags=(--sense lidar) ;;
  *) echo "unknown condition $condition" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --humans $n --episodes 1000 --seed 0 "${flags[@]}" --quiet "$@" \
    --json "$out"
