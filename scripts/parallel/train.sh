#!/usr/bin/env bash
# PPO training runs, every recipe named x the five training seeds, with GNU parallel.
#
#   scripts/parallel/train.sh model1_loading model2_loading
#
# At most $JOBS runs at a time (default: the number of cores), one thread each, into
# results/models/<recipe>/seed<seed>/; a finished run is left as it is and one with
# checkpoints is resumed exactly. Needs GNU parallel and target/release/train-ppo (or $TRAIN_PPO).
set -euo pipefail
if [[ $# -lt 1 ]]; then
    echo "usage: $0 RECIPE..." >&2
    exit 2
fi
bin=${TRAIN_PPO:-target/release/train-ppo}
jobs=${JOBS:-$(nproc)}
one() {
    local bin=$1 recipe=$2 seed=$3
    local out=results/models/$recipe/seed$seed
    if [[ -f $out/model.ppo ]]; then
        return 0
    fi
    if compgen -G "$out/checkpoints/*" > /dev/null; then
        "$bin" --resume "$out" --threads 1 --quiet
    else
        "$bin" --recipe "recipes/$recipe.toml" --seed "$seed" --out "$out" --threads 1 --quiet
    fi
}
export -f one
parallel --halt now,fail=1 -j "$jobs" one "$bin" {1} {2} ::: "$@" ::: 0 1 2 3 4
