#!/usr/bin/env bash
# E30: a shield that holds its margin (--shield-hold: where no action keeps the margin, the
# actions keeping the widest gap any keeps; without it, any action predicted not to collide)
# at margins beside the file's, for the shipped -searched files in the nominal crowd and as
# seen through noise and the lidar (docs/experiments/e27/heldout.sh's conditions, which runs
# it: 1000 development cases, test seed 0; the metric file at 4 people, the paper's at 8).
# Usage: run.sh WORLD CONDITION MARGIN [hold|soft [candidate]]  (MARGIN in the world's units;
#   `soft`: the file's shield, the margin dropped where no action keeps it; `candidate`: with
#   E29's social-force candidate crowd)
#   -> docs/experiments/e30/WORLD-CONDITION-MARGIN-{hold|soft}[-candidate].json
set -euo pipefail
world=$1; condition=$2; margin=$3; kind=${4:-hold}; extra=${5:-}
flags=(--shield-margin "$margin")
case $kind in
  hold) flags+=(--shield-hold) ;;
  soft) ;;
  *) echo "unknown shield $kind (hold or soft)" >&2; exit 2 ;;
esac
case $extra in
  candidate) flags+=(--candidate-crowd human_motion=social-force,robot_visible=true) ;;
  "") ;;
  *) echo "unknown option $extra (candidate)" >&2; exit 2 ;;
esac
exec "$(dirname "$0")/../e27/heldout.sh" "$world" "$condition" \
    "docs/experiments/e30/$world-$condition-$margin-$kind${extra:+-$extra}.json" "${flags[@]}"
