#!/usr/bin/env bash
# The grid that chose the adaptive and composite gains of the scheme-2 ladder (manip/study/reproduce.py,
# LADDER_GAINS), on training objects only: each gain runs the test phase (4 seeds, root seed 0) on
# objects of the training set (cart: its five masses; arm: four draws from the training ranges),
# and `manip report` prints one ladder row per gain. Criterion: the mean over M, B, K of the median
# relative error 0.5 s after a switch. Usage: scripts/adaptive_grid.sh OUT_DIR   (about 10 min here)
set -euo pipefail
out=${1:?usage: $0 OUT_DIR}
manip=${MANIP:-manip}
mkdir -p "$out"
for model in cart arm; do
  if [ $model = arm ]; then
    objs=(--object t1=2.5,5.5,3.5 --object t2=6.5,2.5,7.5 --object t3=8,6,2 --object t4=4,1.5,5)
  else
    objs=(--object m1=1,0,0 --object m3=3,0,0 --object m5=5,0,0 --object m7=7,0,0 --object m9=9,0,0)
  fi
  for est in adaptive composite; do
    for kappa in 1 10; do
      if [ $est = adaptive ] && [ $kappa = 10 ]; then continue; fi
      for gamma in 3 10 30 100 300 1000; do
        d="$out/$model-$est-k$kappa-g$gamma"
        $manip train estimation-$model --seeds 4 --set estimator=$est --set adapt_rate=$gamma \
          --set composite_weight=$kappa --out "$d" --quiet
        $manip eval "$d" "${objs[@]}" --out "$d/train-objects"
      done
    done
  done
done
$manip report "$out"/*/train-objects --out "$out/report"
