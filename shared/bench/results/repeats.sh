#!/usr/bin/env bash
# Repeats of the aims' two cases at 1 kHz (1024 × 1 and 2048 × 3), 6 interleaved rounds each
# (1 s per round per transport), three times in turn; appended to DIR/repeats.txt.
# Run from the repository root: shared/bench/results/repeats.sh DIR
# (used for 2026-12-13-session4/ and 2026-12-14-session5/).
set -euo pipefail
out="${1:?usage: shared/bench/results/repeats.sh DIR}"
mkdir -p "$out"
for k in 1 2 3; do
    for c in "1024 1" "2048 3"; do
        set -- $c
        echo "== repeat $k: --rate 1000 --beams $1 --subscribers $2 --duration 6 --rounds 6" >>"$out/repeats.txt"
        ./launch/bench --rate 1000 --beams "$1" --subscribers "$2" --duration 6 --rounds 6 --json >>"$out/repeats.txt" 2>&1
    done
done
