#!/usr/bin/env bash
# E29's first look (before run.sh): the metric -searched file at 4 people, 300 cases of test
# seed 1 (the development probe stream), predicting with another crowd model than its own
# (--model-set: what the observed lookahead steps), and margins with noisy positions.
# Usage: probes.sh  -> docs/experiments/e29/probes/NAME.json
set -euo pipefail
m=models/metric/navformer-beep-searched.zip; out=docs/experiments/e29/probes; mkdir -p $out
ev() { name=$1; shift; elevnav evaluate $m --humans 4 --episodes 300 --seed 1 --quiet --json $out/$name.json "$@"; }
SFC=(--set human_motion=social-force --set robot_visible=true)                    # the crowd
SF=(--lookahead-model observed --model-set human_motion=social-force --model-set robot_visible=true)
SFB=(--lookahead-model observed --model-set human_motion=social-force)           # blind to the robot
ev nominal
ev nominal-predict-sf "${SF[@]}"
ev nominal-predict-sf-blind "${SFB[@]}"
ev social-force "${SFC[@]}"
ev social-force-predict-sf "${SFC[@]}" "${SF[@]}"
ev social-force-predict-sf-blind "${SFC[@]}" "${SFB[@]}"
ev visible-predict-sf --set robot_visible=true "${SF[@]}"
ev compliance-0.5-predict-sf --set compliance=0.5 "${SF[@]}"
ev delay-1s-predict-sf --set reaction_delay=1.0 "${SF[@]}"
ev door-turn-predict-sf --set door_turn=0.5 "${SF[@]}"
ev noisy-tracked --sense noisy-tracked
ev noisy-tracked-margin-0.05 --sense noisy-tracked --shield-margin 0.05
ev noisy-tracked-margin-0.10 --sense noisy-tracked --shield-margin 0.10
ev noisy-margin-0.05 --sense noisy --shield-margin 0.05
