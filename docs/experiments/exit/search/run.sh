#!/bin/sh
# E24: the metric exit model searching three steps deep (beam 4) on the observed crowd model
# (E22's rule, chosen there on the first 200 development cases at 4 people), on 1000
# development cases per size (test seed 0), uniform placement, the file's margin (0).
set -e
elevnav evaluate models/metric/exit-navformer-beep.zip --episodes 1000 --seed 0 \
  --lookahead 3 --beam 4 --lookahead-model observed --quiet \
  --json docs/experiments/exit/search/metric-margin0.0.uniform.json
