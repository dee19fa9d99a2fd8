#!/bin/sh
# Issue-26 pilot (not the ablation): the issue-13 tuned canonical setting (--preset tuned: 5x5, arity 6,
# 1 output, tanh, probability mode, rate 0.1) alone and with each new operator, on tuning seeds 0-9
# (analysis.sweep's confirm seeds are 0-29; none of the held-out seeds 1000+), budget 100,000, analytic rk4.
# Each folder is a cgpann.evolve run: summary.json (config, seeds, versions, runs) and champions/.
set -e
cd "${CGPANN_SRC:-$(dirname "$0")/../..}"
run() {
  name=$1; shift
  nice -n 10 python -m cgpann.evolve --task canonical --preset tuned --seed 0 --runs 10 --workers 1 \
    --max-evals 100000 --out "${OUT:-results/ablation-pilot}/$name" "$@"
}
run tuned
run tuned+single --mutation-mode single
run tuned+sigma0.3 --weight-sigma 0.3
run tuned+sigma0.3-lognormal --weight-sigma 0.3 --sigma-adaptation lognormal
run tuned+single+sigma0.3 --mutation-mode single --weight-sigma 0.3
run tuned+single+sigma0.3-lognormal --mutation-mode single --weight-sigma 0.3 --sigma-adaptation lognormal
