#!/usr/bin/env bash
# Session 5 repeats of the aims' cases at 1 kHz, 6 interleaved rounds each (1 s per round per
# transport), three times in turn. Run from the repository root.
set -euo pipefail
out="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
for k in 1 2 3; do
    for c in "1024 1" "2048 3"; do
        set -- $c
        echo "== repeat $k: --rate 1000 --beams $1 --subscribers $2 --duration 6 --rounds 6" >>"$out/repeats.txt"
        ./launch/bench --rate 1000 --beams "$1" --subscribers "$2" --duration 6 --rounds 6 --json >>"$out/repeats.txt" 2>&1
    done
done
