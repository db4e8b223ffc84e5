#!/usr/bin/env bash
# The metric exit model (its own rule: a search 3 deep over 4 actions on the observed crowd
# model) with 2 people waiting on the landing, with a shield margin of M metres instead of
# its file's 0: 200 development cases (test seed 0) at 4 and 6 people, uniform.
# Usage: run.sh M  -> docs/experiments/exit-margin/margin-M.json
set -euo pipefail
elevnav evaluate models/metric/exit-navformer-beep.zip --humans 4 6 --episodes 200 --seed 0 \
    --set landing_humans=2 --set "crowd=[3,6]" --shield-margin "$1" --quiet \
    --json docs/experiments/exit-margin/margin-$1.json
# Without people outside (the exit task's own crowd), 1000 cases at 4 people:
#   elevnav evaluate models/metric/exit-navformer-beep.zip --humans 4 --episodes 1000 --seed 0 \
#       --shield-margin M --quiet --json docs/experiments/exit-margin/inside-margin-M.json
