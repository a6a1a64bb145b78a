#!/usr/bin/env bash
# One shard of a bench-planners run per Slurm array task; merge the shards afterwards.
#
#   sbatch --array=0-7 scripts/slurm/bench-array.sh OUT -- --scenario all
#   bench-planners merge OUT/shard-* --out OUT/merged     (after the array has finished)
#
# OUT is a directory on storage every node sees; everything after `--` is passed to
# bench-planners (any options but --out, --shard and --threads). The array's size is
# the number of shards; its indices must run from 0 (--array=0-N-1). The binary is
# $BENCH_PLANNERS, else target/release/bench-planners of the submit directory (build it
# once with `cargo build --release --bin bench-planners` before submitting).
#SBATCH --job-name=bench-planners
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-bench-%A_%a.out
set -euo pipefail
if [[ $# -lt 1 ]]; then
    echo "usage: sbatch --array=0-N-1 $0 OUT [-- bench-planners options]" >&2
    exit 2
fi
out=$1
shift
[[ ${1:-} == "--" ]] && shift
: "${SLURM_ARRAY_TASK_ID:?run this script as a Slurm job array (sbatch --array=0-N-1)}"
count=${SLURM_ARRAY_TASK_COUNT:?}
index=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
bin=${BENCH_PLANNERS:-${SLURM_SUBMIT_DIR:-.}/target/release/bench-planners}
cd "${SLURM_SUBMIT_DIR:-.}"
exec "$bin" "$@" --quiet --shard "$index/$count" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$out/shard-$index"
