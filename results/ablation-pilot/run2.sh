#!/bin/sh
# Issue-26 pilot, second part (items 3 and 4, at a later commit than run.sh's): the same tuned setting, seeds and budget.
set -e
cd "${CGPANN_SRC:-$(dirname "$0")/../..}"
run() {
  name=$1; shift
  nice -n 10 python -m cgpann.evolve --task canonical --preset tuned --seed 0 --runs 10 --workers 1 \
    --max-evals 100000 --out "${OUT:-results/ablation-pilot}/$name" "$@"
}
run tuned+one-fifth --rate-adaptation one-fifth
run tuned+cols-start1-grow50 --cols-start 1 --grow-after 50
