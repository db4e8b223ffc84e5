#!/usr/bin/env bash
# E27: navformer-beep's 3 seeds (E10's: models/seeds/navformer-beep-seed0, the shipped file =
# seed 1, models/seeds/navformer-beep-seed2) deciding on the observed crowd model (positions,
# velocities, radii; everyone heeds a beep as the model's world assumes), shielded; the
# development cases (test seed 0), 1000 at 5-8 humans, uniform. Rules:
#   search        - 2 steps deep over the 4 best actions, margin 0 (a search a robot can run)
#   search-margin - the same with a shield margin of 0.05 (issue 32's paper-world margin)
#   onestep       - one step ahead, margin 0 (the file's rule on the observed crowd model)
#   door-RULE     - RULE (or exact: the file's own rule) on the crowd by the door, 8 humans
# Usage: eval.sh SEED [RULE]  -> docs/experiments/e27/RULE-seedSEED.json
set -euo pipefail
s=$1; rule=${2:-search}
if [ "$s" = 1 ]; then m=models/navformer-beep.zip; else m=models/seeds/navformer-beep-seed$s.zip; fi
where=(); observed=(--lookahead-model observed)
case $rule in door-*) where=(--humans 8 --set placement=door) ;; esac
case ${rule#door-} in
  search) flags=(--lookahead 2 --beam 4) ;;
  search-margin) flags=(--lookahead 2 --beam 4 --shield-margin 0.05) ;;
  onestep) flags=() ;;
  exact) flags=(); observed=() ;;
  *) echo "unknown rule $rule" >&2; exit 2 ;;
esac
elevnav evaluate "$m" --episodes 1000 --seed 0 "${where[@]}" "${flags[@]}" "${observed[@]}" \
    --quiet --json docs/experiments/e27/$rule-seed$s.json
