#!/usr/bin/env bash
# policy.sh OUT POLICY(other|batch|batchsup) -- bench opts
set -uo pipefail
out=$1; pol=$2; shift 2
bin=/work/main/target/release
(cd /work/main && "$bin/lodestar" bench --json "$@" >"$out" 2>&1) &
bench=$!
while kill -0 $bench 2>/dev/null; do
  case $pol in
    batch) for p in $(pgrep -f "$bin/lodestar-"); do chrt -b -p 0 $p 2>/dev/null; done ;;
    batchsup) for p in $(pgrep -f "$bin/lodestar-supervisor"); do chrt -b -p 0 $p 2>/dev/null; done ;;
  esac
  sleep 0.05
done
wait $bench
