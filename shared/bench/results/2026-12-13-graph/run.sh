#!/bin/bash
cd /work/main
B=target/release/lodestar
for cfg in "1000 1024 1 same" "1000 1024 3 same" "1000 2048 1 same" "1000 2048 3 same" "1000 256 1 same" "100 1024 1 same" "12.5 1024 1 same" "saturation 1024 1 same" "saturation 2048 3 same" "1000 1024 1 split" "1000 1024 1 none" "100 2048 3 same" "12.5 2048 3 same" "1000 256 3 same" "100 256 1 same"; do
  set -- $cfg
  d=3; [ "$1" = "12.5" ] && d=8
  f=/tmp/bench_results/r_$1_$2_$3_$4.txt
  echo "=== rate $1 beams $2 subs $3 pin $4 $(date +%T) load $(cut -d' ' -f1 /proc/loadavg)"
  RUST_LOG=error timeout 300 $B bench --rate $1 --beams $2 --subscribers $3 --pin $4 --duration $d --json > $f 2>&1
  grep -v '^{' $f
done
echo DONE
