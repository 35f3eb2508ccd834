#!/usr/bin/env python3
"""Summarises ab.sh's output: per run lodestar/UDS at p50 and p99 and the drops, then per case
and build the median of the runs' ratios and the median per-hop p50 of both transports (µs).

Usage: shared/bench/results/ab_table.py OUT
"""
import json, pathlib, statistics as st, sys

if len(sys.argv) != 2:
    sys.exit(__doc__)
runs = {}
for f in sorted(pathlib.Path(sys.argv[1]).glob("[A-Z]-*.txt")):
    lines = [l for l in f.read_text().splitlines() if l.startswith("{")]
    if not lines:
        continue
    d = json.loads(lines[-1])
    t = {r["transport"]: r for r in d["runs"]}
    v, k, case = f.stem.split("-")
    runs.setdefault((case, v), []).append((int(k), t["iceoryx2"], t["uds-bincode"]))
print("| case | build | runs | lodestar/UDS p50 per run | median | p99 per run | drops per run | lodestar hops p50 µs | UDS hops p50 µs |")
print("|---|---|---|---|---|---|---|---|---|")
for (case, v), xs in sorted(runs.items()):
    xs.sort(key=lambda x: x[0])
    p50 = [l["e2e_ns"]["p50"] / u["e2e_ns"]["p50"] for _, l, u in xs]
    p99 = [l["e2e_ns"]["p99"] / u["e2e_ns"]["p99"] for _, l, u in xs]
    drops = [l["dropped"] for _, l, u in xs]
    hop = lambda r: [h["p50"] / 1e3 for h in r["per_hop_ns"]]
    lh = [st.median(hop(l)[i] for _, l, _ in xs) for i in range(len(xs[0][1]["per_hop_ns"]))]
    uh = [st.median(hop(u)[i] for _, _, u in xs) for i in range(len(xs[0][2]["per_hop_ns"]))]
    f2 = lambda a: " / ".join(f"{x:.2f}" for x in a)
    f1 = lambda a: " / ".join(f"{x:.1f}" for x in a)
    print(f"| {case} | {v} | {len(xs)} | {f2(p50)} | {st.median(p50):.2f} | {f2(p99)} | "
          f"{' / '.join(map(str, drops))} | {f1(lh)} | {f1(uh)} |")
