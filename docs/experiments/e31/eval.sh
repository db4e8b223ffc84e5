#!/usr/bin/env bash
# E31: E25's collision price in the rule a robot runs. The searched rule of the shipped
# -searched files (E27: 2 steps deep over the 4 best actions on the observed crowd model, a
# shield margin of 0.05 in the paper world, 0.01 m in the metric one) with the world its
# lookahead predicts pricing a collision at -2.5 instead of -0.25 (dearer than a timeout, -2),
# shielded and not; 1000 development cases (test seed 0) per size, uniform.
# WORLD paper: navformer-beep's 3 seeds (models/seeds/navformer-beep-seed0, the shipped file =
#   seed 1, models/seeds/navformer-beep-seed2) at 5-8 humans; metric: the shipped metric beep
#   model (one file) at 1-4 people. ARM: base (the paper's price) or price; SHIELD: on | off.
# The shielded base arm is E27's (docs/experiments/e27/search-margin-seedSEED.json,
# metric-search-margin.json).
# Usage: eval.sh WORLD SEED ARM SHIELD  -> docs/experiments/e31/WORLD-seedSEED-ARM-SHIELD.json
set -euo pipefail
world=$1; s=$2; arm=$3; shield=$4
case $world in
  paper)
    if [ "$s" = 1 ]; then m=models/navformer-beep.zip; else m=models/seeds/navformer-beep-seed$s.zip; fi
    margin=0.05 ;;
  metric) m=models/metric/navformer-beep.zip; margin=0.01 ;;
  *) echo "unknown world $world" >&2; exit 2 ;;
esac
case $arm in
  base) price=() ;;
  price) price=(--model-set reward_collision=-2.5) ;;
  *) echo "unknown arm $arm" >&2; exit 2 ;;
esac
case $shield in
  on) off=() ;;
  off) off=(--no-shield) ;;
  *) echo "unknown shield $shield" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --episodes 1000 --seed 0 --lookahead 2 --beam 4 --shield-margin $margin \
    --lookahead-model observed "${price[@]}" "${off[@]}" --quiet \
    --json docs/experiments/e31/$world-seed$s-$arm-$shield.json
