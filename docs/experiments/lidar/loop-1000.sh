#!/usr/bin/env bash
# The lidar loop on 1000 development cases (test seed 0) instead of experiments/lidar_loop.py's
# 200: each shipped beep model through the simulated lidar, detector and tracker
# (`--sense lidar`) and with the true people and the same observed lookahead (`truth`: the
# same decisions as the Navigator fed the simulator's people, tested case by case).
# Usage: loop-1000.sh WORLD WAY   (WORLD metric|paper, WAY truth|lidar)
#        -> docs/experiments/lidar/loop-1000-WORLD-WAY.json
set -euo pipefail
case $1 in
  metric) m=models/metric/navformer-beep.zip; n=4 ;;
  paper) m=models/navformer-beep.zip; n=8 ;;
  *) echo "unknown world $1 (metric or paper)" >&2; exit 2 ;;
esac
case $2 in
  truth) way=(--lookahead-model observed) ;;
  lidar) way=(--sense lidar) ;;
  *) echo "unknown way $2 (truth or lidar)" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --humans $n --episodes 1000 --seed 0 "${way[@]}" --quiet \
    --json docs/experiments/lidar/loop-1000-$1-$2.json
