#!/usr/bin/env bash
# Drops under a stalled consumer: one graph-only round of `lodestar bench` at 1 kHz, 1024 beams,
# during which lodestar-landmarks is stopped (SIGSTOP) for MS milliseconds, 1.5 s into the run.
# Prints what the bench measured: scans sent, commands measured, drops, end-to-end p99.
#   shared/bench/results/stall.sh MS [ROOT]     (ROOT: a checkout with a release build; default .)
set -euo pipefail
ms="${1:?usage: stall.sh MS [ROOT]}"; root="$(cd "${2:-.}" && pwd)"
bin="$(readlink -f "$root/target/release")"
out="$(mktemp)"
(cd "$root" && "$bin/lodestar" bench --rate 1000 --beams 1024 --duration 3 --rounds 1 \
    --graph-only --json >"$out" 2>&1) &
bench=$!
pid=""
for _ in $(seq 1 100); do
    pid="$(pgrep -n -f "$bin/lodestar-landmarks" || true)"
    [ -n "$pid" ] && break
    sleep 0.1
done
[ -n "$pid" ] || { echo "stall.sh: lodestar-landmarks did not start" >&2; exit 1; }
sleep 1.5
s="$(python3 -c "print($ms / 1000)")"
kill -STOP "$pid"; sleep "$s"; kill -CONT "$pid"
wait "$bench"
tail -1 "$out" | python3 -c "
import json, sys
r = json.loads(sys.stdin.read())['runs'][0]
print(f\"stall $ms ms: sent {r['sent']}, measured {r['samples']}, dropped {r['dropped']}, \"
      f\"e2e p99 {r['e2e_ns']['p99'] / 1e6:.2f} ms\")"
rm -f "$out"
