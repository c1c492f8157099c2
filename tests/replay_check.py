"""CI: `lda replay` of a trace.csv reproduces the run's estimate columns to the last bit.

usage: replay_check.py TRACE.csv ESTIMATES.csv
Each `size_`, `d_`, `r_`, `excited_` column of ESTIMATES must be, row by row, the same text
(the shortest decimals of the same f64) as in TRACE; the variants ESTIMATES has must all
be in TRACE.
"""
import csv
import sys

trace, est = (csv.reader(open(p, newline="")) for p in sys.argv[1:3])
ht, he = next(trace), next(est)
cols = [c for c in he if c.split("_")[0] in ("size", "d", "r", "excited")]
if not cols:
    sys.exit("replay_check: no estimate columns in " + sys.argv[2])
missing = [c for c in cols if c not in ht]
if missing:
    sys.exit("replay_check: not in the trace: " + ", ".join(missing))
idx = [(c, ht.index(c), he.index(c)) for c in cols]
rows = 0
for rt, re in zip(trace, est):
    rows += 1
    for c, i, j in idx:
        if rt[i] != re[j]:
            sys.exit(f"replay_check: row {rows}, {c}: trace {rt[i]}, replay {re[j]}")
if next(trace, None) is not None or next(est, None) is not None:
    sys.exit("replay_check: the files have different numbers of rows")
print(f"replay_check: {rows} rows x {len(cols)} estimate columns identical")
