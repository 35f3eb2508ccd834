#!/usr/bin/env bash
# The bench matrix of the README's results table: every case with 3 interleaved rounds, one
# after another, each case's output (stderr lines and the JSON last line) in DIR/<case>.txt.
# Run from the repository root: shared/bench/results/matrix.sh DIR
# (used for 2026-12-13-session3/ to 2026-12-21-session9/; table.py DIR prints the table).
set -euo pipefail
out="${1:?usage: shared/bench/results/matrix.sh DIR}"
mkdir -p "$out"
run() {
    local name="$1"; shift
    echo "== $name: lodestar bench $*" | tee "$out/$name.txt"
    ./launch/bench "$@" --rounds 3 --json >>"$out/$name.txt" 2>&1
}
run r1000_1024_1_same  --rate 1000 --beams 1024 --duration 6
run r1000_2048_3_same  --rate 1000 --beams 2048 --subscribers 3 --duration 6
run r1000_256_1_same   --rate 1000 --beams 256 --duration 6
run r1000_1024_3_same  --rate 1000 --beams 1024 --subscribers 3 --duration 6
run r100_1024_1_same   --rate 100 --beams 1024 --duration 9
run r100_2048_3_same   --rate 100 --beams 2048 --subscribers 3 --duration 9
run r12.5_1024_1_same  --rate 12.5 --beams 1024 --duration 24
run r12.5_2048_3_same  --rate 12.5 --beams 2048 --subscribers 3 --duration 24
run rsat_1024_1_same   --rate saturation --beams 1024 --duration 3
run r1000_1024_1_split --rate 1000 --beams 1024 --duration 6 --pin split
run r1000_1024_1_none  --rate 1000 --beams 1024 --duration 6 --pin none
run r1000_1024_1_other --rate 1000 --beams 1024 --duration 6 --sched other
run r1000_2048_3_other --rate 1000 --beams 2048 --subscribers 3 --duration 6 --sched other
run r1000_1024_1_fifo  --rate 1000 --beams 1024 --duration 6 --sched fifo
run r1000_2048_3_fifo  --rate 1000 --beams 2048 --subscribers 3 --duration 6 --sched fifo
