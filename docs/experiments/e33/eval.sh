#!/usr/bin/env bash
# E33: the -searched rule one step deeper. navformer-beep's 3 seeds (seed 1 = the shipped
# file) on 1000 development cases (test seed 0), shielded, deciding by the shipped -searched
# rule (the observed crowd, margin 0.05, the collision price in the predicted world) but DEPTH
# steps deep over the 4 best actions. WHERE: 8 (default; 8 humans, uniform), small (5-7
# humans, uniform) or door (8 humans, the crowd by the door). SHIELD: on (default) or off
# (the network's own choice: the unshielded run's file name ends in -off).
# Usage: eval.sh SEED DEPTH [WHERE] [SHIELD]
#   -> docs/experiments/e33/seedSEED-depthDEPTH.json (8), seedSEED-depthDEPTH-small.json,
#      door-seedSEED-depthDEPTH.json
set -euo pipefail
s=$1; depth=$2; where=${3:-8}; shield=${4:-on}
if [ "$s" = 1 ]; then m=models/navformer-beep.zip; else m=models/seeds/navformer-beep-seed$s.zip; fi
case $where in
  8) crowd=(--humans 8); out=seed$s-depth$depth ;;
  small) crowd=(--humans 5 6 7); out=seed$s-depth$depth-small ;;
  door) crowd=(--humans 8 --set placement=door); out=door-seed$s-depth$depth ;;
  *) echo "unknown WHERE $where (8, small or door)" >&2; exit 2 ;;
esac
case $shield in
  on) ;;
  off) crowd+=(--no-shield); out=$out-off ;;
  *) echo "unknown SHIELD $shield (on or off)" >&2; exit 2 ;;
esac
elevnav evaluate "$m" "${crowd[@]}" --episodes 1000 --seed 0 --lookahead "$depth" --beam 4 \
    --lookahead-model observed --shield-margin 0.05 --model-set reward_collision=-2.5 --quiet \
    --json docs/experiments/e33/$out.json
