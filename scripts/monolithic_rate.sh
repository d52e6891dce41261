#!/usr/bin/env bash
# The search that chose monolithic-somatic's learning rate (manip/scheme1/config.py, Section 6.4): the
# full 6000 s budget on root seed 100 (2 seeds, seeds nobody reports), criterion the median
# test-phase u_fb shrinkage (sweep.csv's ufb_ratio_median; diverged runs count as infinite).
# Usage: scripts/monolithic_rate.sh OUT_DIR   (about 6 min here)
set -euo pipefail
out=${1:?usage: $0 OUT_DIR}
${MANIP:-manip} sweep monolithic-somatic --grid eta_gate=1e-6,3e-6,1e-5,3e-5,1e-4,1e-3 --seeds 2 --seed 100 \
  --out "$out"
