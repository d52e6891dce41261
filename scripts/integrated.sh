#!/usr/bin/env bash
# Section 7's integrated scheme on one root seed (README, "The integrated scheme (Section 7)"): for
# the arm and the cart, the integrated run, its rungs cue=off and evidence=off and the hard cases
# --mislead and --unknown-cue, each evaluated on the integrated run, and the report whose section
# "Integrated scheme (Section 7)" puts every target beside its measured value.
# Usage: scripts/integrated.sh ROOT_SEED OUT_DIR   (two trainings, eight evaluations)
set -euo pipefail
seed=${1:?usage: $0 ROOT_SEED OUT_DIR}
out=${2:?usage: $0 ROOT_SEED OUT_DIR}
manip=${MANIP:-manip}
runs=()
for model in arm cart; do
  run=$out/integrated-$model
  $manip train integrated-$model --seed "$seed" --out "$run" --quiet
  for case in cue-off evidence-off mislead unknown-cue; do
    $manip eval "$run" --$case --quiet
  done
  runs+=("$run" "$run/eval-cue-off" "$run/eval-evidence-off" "$run/eval-mislead" "$run/eval-unknown-cue")
done
$manip report "${runs[@]}" --out "$out/report"
