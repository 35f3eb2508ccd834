#!/usr/bin/env python3
"""Prints the README's results table from the JSON last lines of DIR's *.txt files (matrix.sh's output).

Usage: shared/bench/results/table.py DIR
"""
import json, pathlib, sys

if len(sys.argv) != 2:
    sys.exit(__doc__)
here = pathlib.Path(sys.argv[1])
order = ["12.5", "100", "1000", "saturation"]
rows = []
runs = []
for f in sorted(p for p in here.glob("r*.txt") if not p.name.startswith("repeat")):
    lines = [l for l in f.read_text().splitlines() if l.startswith("{")]
    if lines:
        runs.append(json.loads(lines[-1]))
# The bench's default policy is not named in the table: `slices` since session 8, `other` before.
default = "slices" if any(d["runs"][0].get("sched") == "slices" for d in runs) else "other"
for d in runs:
    g, u = d["runs"][0], d["runs"][1]
    fl = d["floor_one_way_ns"]["p50"]
    rate = "saturation" if g["rate_hz"] == 0 else f"{g['rate_hz']:g}"
    pin = g["pin"] if g.get("sched", "other") == default else f"{g['pin']}, {g['sched']}"
    rows.append((order.index(rate) if rate in order else 9, g["beams"], g["subscribers"], pin, rate, g, u, fl,
                 d.get("round_ratios_p50", []), d["machine"]["loadavg"][0]))
rows.sort(key=lambda r: (r[3] != "same", r[3], r[0], r[1], r[2]))
print("| rate Hz | beams | subs | pin (sched) | lodestar p50 / p99 µs | UDS p50 / p99 µs | lodestar/UDS p50, p99 | per round p50 | lodestar/(4·floor) p50 | drops / samples |")
print("|---|---|---|---|---|---|---|---|---|---|")
for _, beams, subs, pin, rate, g, u, fl, rr, load in rows:
    ge, ue = g["e2e_ns"], u["e2e_ns"]
    rr = " / ".join(f"{x:.2f}" for x in rr if x is not None)
    print(f"| {rate} | {beams} | {subs} | {pin} | {ge['p50']/1e3:.1f} / {ge['p99']/1e3:.1f} | "
          f"{ue['p50']/1e3:.1f} / {ue['p99']/1e3:.1f} | {ge['p50']/ue['p50']:.2f}, {ge['p99']/ue['p99']:.2f} | "
          f"{rr} | {ge['p50']/(4*fl):.1f} | {g['dropped']} / {g['samples']} |")
