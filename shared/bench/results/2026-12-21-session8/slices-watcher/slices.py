#!/usr/bin/env python3
"""Watcher: while `lodestar bench` runs, gives the data path of both pipelines (graph and UDS
chain; not the floor, not the supervisor, not extra subscribers) EEVDF slices that shorten
along the chain (sched_setattr, SCHED_OTHER, sched_runtime), so a woken consumer's virtual
deadline is earlier than its preempted producer's. Usage: slices.py US0,US1,US2,US3,US4 -- cmd..."""
import ctypes, json, os, struct, subprocess, sys, time
sl = [int(x) * 1000 for x in sys.argv[1].split(",")]
cmd = sys.argv[sys.argv.index("--") + 1:]
libc = ctypes.CDLL(None, use_errno=True)
GRAPH = {"lodestar-scan": 0, "lodestar-landma": 1, "lodestar-orient": 2, "lodestar-contro": 3, "lodestar-motor-": 4}
done = set()
def index_of(pid):
    try:
        comm = open(f"/proc/{pid}/comm").read().strip()
        if comm in GRAPH:
            return GRAPH[comm]
        if comm.startswith("lodestar-bench"):
            argv = open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")
            if len(argv) > 2 and argv[1] == b"node":
                spec = json.loads(argv[2])
                s = spec.get("stage")
                if not s or s.get("branch", 0) != 0:
                    return None
                if s.get("with_supervisor") and s["index"] == s["hops"] + 1:
                    return None
                return s["index"]
    except (OSError, ValueError, KeyError):
        return None
    return None
def setslice(tid, ns):
    attr = struct.pack("=IIQiIQQQII", 56, 0, 0, 0, 0, ns, 0, 0, 0, 0)
    buf = ctypes.create_string_buffer(attr, 56)
    r = libc.syscall(314, tid, buf, 0)
    return r == 0 or ctypes.get_errno()
p = subprocess.Popen(cmd)
while p.poll() is None:
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) in done:
            continue
        i = index_of(d)
        if i is None or i >= len(sl) or sl[i] == 0:
            continue
        for t in os.listdir(f"/proc/{d}/task"):
            r = setslice(int(t), sl[i])
            if r is not True:
                print(f"slices.py: {d}/{t}: errno {r}", file=sys.stderr)
        done.add(int(d))
    time.sleep(0.02)
sys.exit(p.returncode)
