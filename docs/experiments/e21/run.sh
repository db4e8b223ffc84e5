#!/bin/sh
# E21: the robust beep models (docs/experiments.md): each shipped beep recipe's model
# fine-tuned for 4000 RL episodes in randomised crowds with the observed lookahead, three
# seeds per world, two runs at a time (one thread each). Paper world: seed S starts from its
# recipe's seed-S model; metric world: every seed from the shipped model (the only one kept).
# Then: python experiments/robust_models.py --ship (picks each world's best seed by validation).
set -e
RUNS=${RUNS:-runs/e21}
paper() {
    case $1 in 1) init=navformer-beep.zip ;; *) init=seeds/navformer-beep-seed$1.zip ;; esac
    elevnav train navformer-beep-robust --set seed=$1 --set init_from=$init --runs "$RUNS" --quiet
}
metric() { elevnav train metric-navformer-beep-robust --set seed=$1 --runs "$RUNS" --quiet; }
metric 0 & metric 1 & wait
metric 2 & paper 1 & wait
paper 0 & paper 2 & wait
