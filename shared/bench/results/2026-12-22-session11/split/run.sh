#!/usr/bin/env bash
# Session 11: the wake-up / work split, 3 runs per case at 1 kHz, default options otherwise.
# Usage: shared/bench/results/2026-12-22-session11/split/run.sh  (from the repository root)
set -euo pipefail
dir=$(dirname "$0")
for k in 1 2 3; do
  for c in "1024 1" "2048 3"; do
    set -- $c
    out="$dir/b$1-s$2-run$k.txt"
    ./launch/bench --rate 1000 --duration 6 --beams "$1" --subscribers "$2" --json > "$out" 2>&1
  done
done
