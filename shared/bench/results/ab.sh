#!/usr/bin/env bash
# A/B comparison of two builds of lodestar on the aims' two cases at 1 kHz (1024 × 1 and
# 2048 × 3), alternating A and B, each run 6 interleaved rounds (`--duration 6 --rounds 6`).
#   shared/bench/results/ab.sh OUT K A_ROOT B_ROOT
# A_ROOT and B_ROOT are checkouts (git worktrees) whose `target/release` (or `$X_TARGET`, when
# A_TARGET / B_TARGET are set) holds a release build of the workspace; K is the number of
# pairs per case. A_OPTS / B_OPTS add bench options to one side (e.g. A and B the same
# checkout, B_OPTS="--sched slices"). Each run's output goes to OUT/<A|B>-<k>-<beams>x<subs>.txt;
# `ab_table.py OUT` summarises them. Do not build anything while it runs.
set -euo pipefail
out="${1:?usage: ab.sh OUT K A_ROOT B_ROOT}"; k="${2:?K}"; a="${3:?A_ROOT}"; b="${4:?B_ROOT}"
mkdir -p "$out"
for i in $(seq 1 "$k"); do
    for c in "1024 1" "2048 3"; do
        set -- $c
        for v in A B; do
            if [ "$v" = A ]; then root="$a"; tgt="${A_TARGET:-$a/target}"; opts="${A_OPTS:-}"
            else root="$b"; tgt="${B_TARGET:-$b/target}"; opts="${B_OPTS:-}"; fi
            # shellcheck disable=SC2086 # the options split into words
            (cd "$root" && "$tgt/release/lodestar" bench --rate 1000 --beams "$1" --subscribers "$2" \
                --duration 6 --rounds 6 --json $opts) >"$out/$v-$i-$1x$2.txt" 2>&1
        done
    done
done
