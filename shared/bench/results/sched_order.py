#!/usr/bin/env python3
"""Run order of a pipeline's processes on one CPU, from `perf script -F comm,pid,time,event,trace`
of sched_switch/sched_wakeup events (made by sched_trace.sh).

    sched_order.py TRACE.txt PS.txt

PS.txt (`ps -eo pid=,args=` taken during the trace) names the processes: the graph's services by
binary (lodestar-scan, ...), the UDS chain's stages by the stage spec in their command line
(index 0 scan ... 4 motor, 5 supervisor, branches recorder / viewer).

A cycle starts when the source is switched in from idle (its timer fired) and ends when the
motor stage leaves the CPU. Each cycle is printed as the sequence of activations up to then; a
`*` marks a process that left the CPU still runnable (preempted by the process it woke), so a
name that comes back later in the same cycle is the rest of a preempted turn on the critical
path. Prints the most common orders, each process's activation length (median, p90) and the
cycle length (source in → motor out).
"""
import collections
import json
import re
import sys

ROLES = {"lodestar-scan": "scan", "lodestar-landmarks": "landmarks",
         "lodestar-orientation": "orientation", "lodestar-controller": "control",
         "lodestar-motor-bridge": "motor", "lodestar-supervisor": "supervisor"}
MAIN = ["scan", "landmarks", "orientation", "control", "motor", "supervisor"]


def roles(ps_path):
    out = {}
    for line in open(ps_path):
        parts = line.split(None, 1)
        if len(parts) < 2:
            continue
        pid, args = parts
        argv = args.split()
        exe = argv[0].rsplit("/", 1)[-1]
        if exe in ROLES:
            out[pid] = ROLES[exe]
        elif exe == "lodestar-bench" and len(argv) > 2 and argv[1] == "node":
            try:
                spec = json.loads(args.split(None, 2)[2])
            except ValueError:
                continue
            st = spec.get("stage")
            if not st:
                out[pid] = "floor"
            elif st.get("branch", 0):
                out[pid] = ["", "recorder", "viewer"][min(st["branch"], 2)]
            else:
                out[pid] = MAIN[min(st.get("index", 0), 5)]
    return out


SWITCH = re.compile(r"prev_comm=.*? prev_pid=(\d+) .*prev_state=(\S+) ==> next_comm=.*? next_pid=(\d+)")


def main():
    names = roles(sys.argv[2])
    cycles, cur, running, since = [], None, None, None
    for line in open(sys.argv[1]):
        if "sched_switch" not in line:
            continue
        m = SWITCH.search(line)
        t = float(re.search(r" ([\d.]+): ", line).group(1)) * 1e6
        prev, state, nxt = m.group(1), m.group(2), m.group(3)
        if running is not None and cur is not None:
            cur.append((running, since, t, state))
        if names.get(nxt) == "scan" and prev == "0":
            if cur:
                cycles.append(cur)
            cur = []
        running = names.get(nxt, "idle" if nxt == "0" else "other")
        since = t
    orders, per, lengths = collections.Counter(), collections.defaultdict(list), []
    for c in cycles:
        seq = []
        for who, a, b, state in c:
            seq.append(who + ("*" if state.startswith("R") else ""))
            per[who].append(b - a)
            if who == "motor":
                lengths.append(b - c[0][1])
                break
        else:
            continue
        orders[" ".join(seq)] += 1
    n = sum(orders.values())
    if not n:
        print("no complete cycle found")
        return
    lengths.sort()
    print(f"{n} cycles; source in -> motor out: median {lengths[n // 2]:.0f} us, "
          f"p90 {lengths[int(n * 0.9)]:.0f} us")
    back = sum(k for o, k in orders.items() if len(set(s.rstrip('*') for s in o.split())) < len(o.split()))
    print(f"cycles where a preempted turn comes back before the motor stage: {back} ({100 * back / n:.0f} %)")
    for o, k in orders.most_common(6):
        print(f"  {k:5d} ({100 * k / n:3.0f} %)  {o}")
    for who in MAIN + ["recorder", "viewer", "other"]:
        v = sorted(per.get(who, []))
        if v:
            print(f"  {who:12s} activations {len(v):5d}  median {v[len(v) // 2]:5.1f} us  "
                  f"p90 {v[int(len(v) * 0.9)]:5.1f} us")


if __name__ == "__main__":
    main()
