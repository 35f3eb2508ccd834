#!/usr/bin/env bash
# One `lodestar bench` run with every process of both pipelines and the floor switched to
# SCHED_BATCH by a watcher (every 50 ms), or left alone: the session 7 SCHED_BATCH experiment.
# Run from the repository root after `cargo build --release --workspace`:
#   shared/bench/results/2026-12-21-session7/batch/policy.sh OUT other|batch [bench options]
# e.g. `... OUT batch --rate 1000 --beams 1024 --duration 6 --rounds 3`.
set -uo pipefail
out="${1:?usage: policy.sh OUT other|batch [bench options]}"; pol="${2:?other|batch}"; shift 2
bin="$(pwd)/target/release"
"$bin/lodestar" bench --json "$@" >"$out" 2>&1 &
bench=$!
while kill -0 "$bench" 2>/dev/null; do
    if [ "$pol" = batch ]; then
        for p in $(pgrep -f "$bin/lodestar-"); do chrt -b -p 0 "$p" 2>/dev/null; done
    fi
    sleep 0.05
done
wait "$bench"
