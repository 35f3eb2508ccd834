"""Per run of an A/B folder (ab.sh's OUT/set*/<A|B>-<k>-<beams>x<subs>.txt): lodestar/(4·floor)
p50 and, per case and build, the medians of it, of UDS/(4·floor), and of lodestar/UDS at p50 and
p99. Usage: python3 floor_ratio.py DIR (DIR holds the set* folders)."""
import json,sys,glob,os,statistics as st
rows={}
for f in sorted(glob.glob(sys.argv[1]+'/*/*.txt')):
    l=[x for x in open(f) if x.startswith('{')][-1]; d=json.loads(l)
    fl=d['floor_one_way_ns']['p50']
    r={x['transport']:x for x in d['runs']}
    lo=r['iceoryx2']['e2e_ns']; u=r['uds-bincode']['e2e_ns']
    v,k,c=os.path.basename(f)[:-4].split('-')
    rows.setdefault((c,v),[]).append((lo['p50']/4/fl, u['p50']/4/fl, lo['p50']/u['p50'], lo['p99']/u['p99'], lo['p50']/1e3, fl/1e3))
for (c,v),xs in sorted(rows.items()):
    print(c,v,'lo/(4f)',' '.join(f'{x[0]:.2f}' for x in xs),'median',f'{st.median(x[0] for x in xs):.2f}','| uds/(4f) median',f'{st.median(x[1] for x in xs):.2f}','| lo/uds p50 med',f'{st.median(x[2] for x in xs):.2f}','p99 med',f'{st.median(x[3] for x in xs):.2f}')
