"""The scheduling cycle of a bench run, from `perf sched record -o F -- sleep 2` taken while one
phase of `lodestar bench` runs: the commonest order of the tasks that run on CPU 0 between two
idle periods (one 1 kHz cycle), then each segment's median run time, its p90 and its median
scheduling delay (wake-up to running), µs. Usage: python3 cycle.py F (needs perf)."""
import subprocess,sys,collections,statistics as st
f=sys.argv[1]
out=subprocess.run(['perf','sched','timehist','-i',f],capture_output=True,text=True).stdout.splitlines()[3:]
cycles=[];cur=[]
for l in out:
    p=l.split()
    if len(p)<6: continue
    cpu=p[1]; name=p[2].split('[')[0]
    if cpu!='[0000]': continue
    try: wait,delay,run=map(float,p[-3:])
    except: continue
    if name=='<idle>':
        if cur: cycles.append(cur); cur=[]
        continue
    cur.append((name,run*1000,delay*1000))
seqs=collections.Counter(tuple(n for n,_,_ in c) for c in cycles)
for s,n in seqs.most_common(3): print(n,' > '.join(x[9:16] if x.startswith('lodestar-') else x for x in s))
top=seqs.most_common(1)[0][0]
cols=[[] for _ in top]; dl=[[] for _ in top]
for c in cycles:
    if tuple(n for n,_,_ in c)==top:
        for i,(n,r,d) in enumerate(c): cols[i].append(r); dl[i].append(d)
print('segment medians us (run, sched delay):')
for i,n in enumerate(top): print(f'  {i:2d} {n:18s} run {st.median(cols[i]):6.1f}  p90 {sorted(cols[i])[int(.9*len(cols[i]))]:6.1f}  delay {st.median(dl[i]):5.1f}')
print('sum of run:', round(sum(st.median(c) for c in cols),1))
