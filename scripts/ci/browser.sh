#!/usr/bin/env bash
# CI: the replay page in a real browser. A short traced run of seven planners on
# unloading_fence, its replay page, then tests/browser/replay.test.mjs in headless
# Chromium (Debian's package, installed here when missing) driven by playwright-core
# (from the npm registry, versions locked in tests/browser/package-lock.json; Node.js and
# npm from Debian's packages when the machine has none).
#
#   scripts/ci/browser.sh BIN     # BIN: a built bench-planners (target/debug/bench-planners)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=$(realpath "${1:?usage: $0 BENCH_PLANNERS_BINARY}")
if ! command -v chromium > /dev/null; then
    apt-get install -y -qq --no-install-recommends chromium > /dev/null 2>&1 \
        || { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium > /dev/null; }
fi
chromium --version
if ! command -v npm > /dev/null; then
    apt-get install -y -qq --no-install-recommends nodejs npm > /dev/null 2>&1 \
        || { apt-get update -qq && apt-get install -y -qq --no-install-recommends nodejs npm > /dev/null; }
fi
node --version
(cd tests/browser && npm ci --no-audit --no-fund --loglevel=error)
work=target/ci-replay
rm -rf "$work"
"$bin" --scenario unloading_fence --episodes 2 --traces 2 --no-plots --quiet --no-timings \
    --planners rrt-mpc,rrt-track,rrt-zvd,jrrt-mpc,direct-track,direct-mpc,direct-zvd --out "$work"
"$bin" replay "$work"
CHROMIUM=$(command -v chromium) node tests/browser/replay.test.mjs "$work" "$work/replay-screenshot.png"
