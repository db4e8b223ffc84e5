#!/bin/sh
# E24: each no-beep exit run's best checkpoint on the development cases (test seed 0, 1000
# per size, its own rule: one step ahead, shielded, the exact lookahead), uniform and by the
# door. Usage: nobeep-eval.sh RUN_FOLDER NAME   (NAME: navformer-seedK or metric-navformer-seedK)
set -e
run=$1; name=$2; out=docs/experiments/exit
cp "$run/best.zip" $out/$name.zip
cp "$run/summary.json" $out/$name.summary.json
for placement in uniform door; do
  elevnav evaluate $out/$name.zip --episodes 1000 --seed 0 --set placement=$placement --quiet \
    --json $out/$name.$placement.json
done
