#!/usr/bin/env bash
# E33: the -searched rule one step deeper. navformer-beep's 3 seeds (seed 1 = the shipped
# file) at 8 humans, 1000 development cases (test seed 0), uniform, shielded, deciding by the
# shipped -searched rule (the observed crowd, margin 0.05, the collision price in the
# predicted world) but DEPTH steps deep over the 4 best actions.
# Usage: eval.sh SEED DEPTH  -> docs/experiments/e33/seedSEED-depthDEPTH.json
set -euo pipefail
s=$1; depth=$2
if [ "$s" = 1 ]; then m=models/navformer-beep.zip; else m=models/seeds/navformer-beep-seed$s.zip; fi
elevnav evaluate "$m" --humans 8 --episodes 1000 --seed 0 --lookahead "$depth" --beam 4 \
    --lookahead-model observed --shield-margin 0.05 --model-set reward_collision=-2.5 --quiet \
    --json docs/experiments/e33/seed$s-depth$depth.json
