#!/usr/bin/env bash
# E25 (issue 33 item 3): navformer-beep's shipped recipe trained as a policy that must be safe
# by itself: no shield while training or validating (collisions reach the memory) and a
# collision that costs more than a timeout (-2.5 against -2.0). Usage: train.sh SEED [SEED...]
set -euo pipefail
for s in "$@"; do
  elevnav train navformer-beep --set seed=$s --set shield=false \
      --set world.reward_collision=-2.5 --runs runs/e25-safe-seed$s --quiet
done
