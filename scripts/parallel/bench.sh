#!/usr/bin/env bash
# A bench-planners run in N shards on one workstation with GNU parallel, then merged.
#
#   scripts/parallel/bench.sh 4 OUT -- --scenario all
#
# Runs shards 0..N-1 (at most $JOBS at a time, default: the number of cores, one thread
# each), then `bench-planners merge` into OUT/merged. Needs GNU parallel (Debian package
# `parallel`) and target/release/bench-planners (or $BENCH_PLANNERS).
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 N OUT [-- bench-planners options]" >&2
    exit 2
fi
n=$1
out=$2
shift 2
[[ ${1:-} == "--" ]] && shift
bin=${BENCH_PLANNERS:-target/release/bench-planners}
jobs=${JOBS:-$(nproc)}
seq 0 $((n - 1)) | parallel --halt now,fail=1 -j "$jobs" \
    "$bin" "$@" --quiet --threads 1 --shard "{}/$n" --out "$out/shard-{}"
"$bin" merge "$out"/shard-* --out "$out/merged"
