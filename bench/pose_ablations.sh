#!/usr/bin/env bash
# Issue 16 items 1 and 7: train the equal-budget ablations one after another (6-parameter reference,
# Zhou's 6D, DIP-style baseline), each resumable: rerun this script after an interruption and every
# run continues from its checkpoint (a finished run, with its model.pt, is skipped). Then evaluate
# them with bench/pose_ablations_eval.py. Training output in runs/ablation-<kind> (not committed).
#   bench/pose_ablations.sh [kind ...]     # default: 6param 6d dip
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_WAIT_POLICY=PASSIVE
for kind in "${@:-6param 6d dip}"; do
  for k in $kind; do
    out="runs/ablation-$k"
    if [[ -f "$out/model.pt" ]]; then echo "$out: done"; continue; fi
    resume=()
    [[ -f "$out/checkpoint.pt" ]] && resume=(--resume)
    echo "$(date -u +%H:%M:%S) $out: start ${resume[*]:-}"
    /usr/bin/time -f "$out: %e s wall, %U s user, %S s sys" nice .venv/bin/imocap train pose \
      --config "imocap/train/configs/ablation-$k.json5" --out "$out" --threads 1 --no-progress "${resume[@]}"
  done
done
