#!/usr/bin/env bash
# E27 in the metric world: the shipped metric beep model (one file; its seeds were not kept),
# 1000 development cases (test seed 0) at 1-4 people, uniform, shielded, on the observed crowd
# model. Rules: onestep; search (2 deep over the 4 best actions); search-margin (the same with
# the metric world's margin, 0.01 m, from issue 32's table). The file's own rule (one step,
# exact) is docs/robot-conditions.json's nominal row.
# Usage: metric.sh RULE  -> docs/experiments/e27/metric-RULE.json
set -euo pipefail
case $1 in
  search) flags=(--lookahead 2 --beam 4) ;;
  search-margin) flags=(--lookahead 2 --beam 4 --shield-margin 0.01) ;;
  onestep) flags=() ;;
  *) echo "unknown rule $1" >&2; exit 2 ;;
esac
elevnav evaluate models/metric/navformer-beep.zip --episodes 1000 --seed 0 "${flags[@]}" \
    --lookahead-model observed --quiet --json docs/experiments/e27/metric-$1.json
