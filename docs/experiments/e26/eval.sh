#!/usr/bin/env bash
# E26, the like-for-like paper block: every model unshielded (the paper's policy), one step
# ahead with the exact lookahead, each in the world it was trained in, on the development
# cases (test seed 0, 1000 per size, 6-8 people as the paper's tables, uniform placement).
# Usage: eval.sh NAME  -> docs/experiments/e26/NAME.json, NAME one of:
#   orca                       the baseline (deterministic)
#   sarl-seedK, navformer-seedK
#                              E5's seeds: the paper's exploration (epsilon 0.5 for 5000
#                              RL episodes), 10 SGD batches per episode
#   paper-sarl-beep-seedK, paper-navformer-beep-seedK
#                              E8's control group: the same recipe with the beep, trained in
#                              the paper's crowd (beeped people creep aside for 5.75 s)
#   full-VARIANT               the paper's whole schedule (100 SGD batches), one seed each
#   yield-navformer-beep-seedK E8: trained with people who step aside (2 s), the paper's
#                              exploration
# (E10's seeds, epsilon 0.1 throughout, unshielded and shielded: E25's base arm.)
# All of them: for n in $(eval.sh --list); do eval.sh $n; done
set -euo pipefail
E=docs/experiments/e26
names=(orca full-sarl full-navformer full-sarl-beep full-navformer-beep)
for k in 0 1 2; do
  names+=(sarl-seed$k navformer-seed$k paper-sarl-beep-seed$k paper-navformer-beep-seed$k
          yield-navformer-beep-seed$k)
done
if [ "$1" = --list ]; then printf '%s\n' "${names[@]}"; exit 0; fi
case $1 in
  orca) m=orca ;;
  full-*) m=models/full/${1#full-}.zip ;;
  sarl-seed*|navformer-seed*) m=docs/experiments/e5/$1.zip ;;
  paper-*) m=docs/experiments/e8/paper/${1#paper-}.zip ;;
  yield-*) m=docs/experiments/e8/${1#yield-}.zip ;;
  *) echo "unknown row $1 (eval.sh --list)" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --humans 6 7 8 --episodes 1000 --seed 0 --no-shield --quiet --json $E/$1.json
