#!/usr/bin/env bash
# CI: a traced bench-planners run split into shards on a single-node Slurm cluster (the
# job-array script) and with GNU parallel, each merged and compared byte for byte with
# the whole run (meta.json aside, which names the shards and the machine).
#
#   scripts/ci/shards.sh BIN     # BIN: a built bench-planners (target/debug/bench-planners)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=$(realpath "${1:?usage: $0 BENCH_PLANNERS_BINARY}")
work=$(mktemp -d)
trap 'scripts/slurm/local-cluster.sh stop || true; rm -rf "$work"' EXIT
run=(--scenario unloading_fence --planners direct-track,rrt-mpc,direct-mpc --episodes 3 --traces 2 --no-timings)

"$bin" "${run[@]}" --quiet --threads 2 --out "$work/whole"

same() {
    diff -r --exclude=meta.json "$work/whole" "$1" > /dev/null \
        || { echo "shards: $1 differs from the whole run" >&2; diff -rq --exclude=meta.json "$work/whole" "$1" >&2; exit 1; }
    echo "shards: $2 merged = whole run ($(ls "$1" | wc -l) files)"
}

# Slurm: three array tasks, then the merge.
scripts/slurm/local-cluster.sh start
BENCH_PLANNERS=$bin sbatch --wait --quiet --array=0-2 --cpus-per-task=1 \
    --output="$work/slurm-%a.out" scripts/slurm/bench-array.sh "$work/slurm" -- "${run[@]}" \
    || { cat "$work"/slurm-*.out >&2; exit 1; }
"$bin" merge "$work"/slurm/shard-* --out "$work/slurm/merged"
same "$work/slurm/merged" "Slurm array (3 tasks)"

# GNU parallel: four shards on this machine.
command -v parallel > /dev/null || apt-get install -y -qq --no-install-recommends parallel > /dev/null 2>&1 \
    || { apt-get update -qq && apt-get install -y -qq --no-install-recommends parallel > /dev/null 2>&1; }
BENCH_PLANNERS=$bin JOBS=2 scripts/parallel/bench.sh 4 "$work/parallel" -- "${run[@]}"
same "$work/parallel/merged" "GNU parallel (4 shards)"
