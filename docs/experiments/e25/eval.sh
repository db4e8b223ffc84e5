#!/usr/bin/env bash
# E25: each arm's 3 seeds on the development cases (test seed 0, 1000 per size, 5-8 people,
# uniform, one step ahead, the exact lookahead), shielded and not. Arms:
#   base  - navformer-beep's recipe as shipped (E10's seeds: models/seeds/navformer-beep-seed0,
#           models/navformer-beep.zip = seed 1, models/seeds/navformer-beep-seed2)
#   price - the same files deciding with a collision costing -2.5 (--set reward_collision=-2.5:
#           the simulator's reward, which the exact lookahead steps): no retraining
#   safe  - trained unshielded with the collision at -2.5 (train.sh; best.zip of each run,
#           copied here as safe-seedK.zip), in their own world (which records the -2.5)
# Usage: eval.sh ARM SEED   -> docs/experiments/e25/ARM-seedSEED.{shield,noshield}.json
set -euo pipefail
arm=$1; s=$2; E=docs/experiments/e25
case $arm in
  base|price) if [ "$s" = 1 ]; then m=models/navformer-beep.zip; else m=models/seeds/navformer-beep-seed$s.zip; fi ;;
  safe) m=$E/safe-seed$s.zip ;;
  *) echo "unknown arm $arm" >&2; exit 2 ;;
esac
extra=(); [ "$arm" = price ] && extra=(--set reward_collision=-2.5)
for shield in shield noshield; do
  flag=(); [ "$shield" = noshield ] && flag=(--no-shield)
  elevnav evaluate "$m" --episodes 1000 --seed 0 "${extra[@]}" "${flag[@]}" --quiet \
      --json $E/$arm-seed$s.$shield.json
done
