#!/bin/sh
# E24: the no-beep navformer recipes on the exit task, 3 seeds in each world, two at a time.
set -e
for seed in 0 1 2; do
  elevnav train exit-navformer --set seed=$seed --set name=exit-navformer-seed$seed --runs runs/e24 --quiet &
  elevnav train metric-exit-navformer --set seed=$seed --set name=metric-exit-navformer-seed$seed --runs runs/e24 --quiet
  wait
done
