#!/usr/bin/env bash
# The order in which the pipelines' processes run on CPU 0, from the kernel's scheduler events:
# one round of `lodestar bench` (default placement: every process on CPU 0) with `perf record` of
# sched_switch and sched_wakeup on CPU 0 for 1 s in the middle of the graph's and of the UDS
# chain's measurement, then `sched_order.py` on both.
#   shared/bench/results/sched_trace.sh OUT [ROOT] [-- lodestar bench options]
# e.g. `shared/bench/results/sched_trace.sh /tmp/trace . -- --rate 1000 --beams 1024`.
# Needs `perf` and root (tracepoints). Tracing costs time per event, so the activations it shows
# are longer than untraced ones: read the orders and the relative sizes, not the absolute µs.
# Writes OUT/bench.txt, OUT/{graph,uds}.{ps,data,txt} and prints the two summaries.
set -euo pipefail
out="${1:?usage: sched_trace.sh OUT [ROOT] [-- bench options]}"; shift
root="."
if [ $# -gt 0 ] && [ "$1" != "--" ]; then root="$1"; shift; fi
[ $# -gt 0 ] && [ "$1" = "--" ] && shift
root="$(cd "$root" && pwd)"; here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bin="$(readlink -f "$root/target/release")"
command -v perf >/dev/null || { echo "sched_trace.sh: perf is not installed" >&2; exit 1; }
mkdir -p "$out"
duration=8
(cd "$root" && "$bin/lodestar" bench --duration "$duration" --rounds 1 "$@" >"$out/bench.txt" 2>&1) &
bench=$!
# Waits for a process whose command line matches $1, then traces 1 s after 1.5 s of it.
trace() {
    local what="$1" name="$2"
    for _ in $(seq 1 300); do
        pgrep -f "$what" >/dev/null && break
        sleep 0.05
    done
    pgrep -f "$what" >/dev/null || { echo "sched_trace.sh: no process matching $what" >&2; return 1; }
    sleep 1.5
    ps -eo pid=,args= >"$out/$name.ps"
    perf record -q -e sched:sched_switch -e sched:sched_wakeup -C 0 -o "$out/$name.data" \
        sleep 1 >/dev/null 2>&1
    perf script -i "$out/$name.data" -F comm,pid,time,event,trace >"$out/$name.txt" 2>/dev/null
}
trace "$bin/lodestar-motor-bridge" graph
trace '"transport":"uds' uds
wait "$bench"
for name in graph uds; do
    echo "== $name"
    python3 "$here/sched_order.py" "$out/$name.txt" "$out/$name.ps"
done
