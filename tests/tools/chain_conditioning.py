"""How well a model's long observer chains are conditioned, in extended precision.

Usage: python3 tests/tools/chain_conditioning.py MODEL.json FAULT [ORDERS] [DIGITS]
(needs `pip install mpmath`; numeric models only: every entry of F a number).

For the observer of FAULT blind to every other fault, the rows of a chain of order k lie,
read from its end, in the subspaces (lda-synth's linalg::chain docs)

    S_0 = {0},  S_j = {phi : phi E_other = 0,  phi F in S_{j-1} + row C},

and an observer of order k exists exactly where some combination of the rows of C lies in
S_k. This computes every S_j with orthonormal bases at DIGITS significant digits (default 40)
and prints, per j, its dimension and the distance of the outputs' span to it (the smallest
singular value of C Z_j, Z_j an orthonormal basis of the complement, C with unit rows). An
order exists where that distance is zero; in double precision (16 digits, rank decisions at
1e-9) only distances well above 1e-9 and exact zeros can be told apart, and the rounding of
the recursion itself grows with j, which the same run at two precisions shows.
"""

import json
import sys
from fractions import Fraction

from mpmath import matrix, mp, mpf, sqrt, svd_r


def number(x):
    fr = Fraction(str(x))
    return mpf(fr.numerator) / fr.denominator


def load(path, fault):
    m = json.load(open(path))
    names = [s["name"] for s in m["states"]]
    n = len(names)
    f = matrix(n, n)
    for i in range(n):
        for j in range(n):
            f[i, j] = number(m["F"][i][j])
    outs = m["outputs"]
    c = matrix(len(outs), n)
    for a, o in enumerate(outs):
        c[a, names.index(o)] = 1
    others = [x for x in m["faults"] if x["name"] != fault]
    e = matrix(n, len(others))
    for a, x in enumerate(others):
        e[names.index(x["enters"]), a] = 1
    return f, c, e


def split(m, tol):
    """(rank, left null space as columns, singular values) of m."""
    u, s, _ = svd_r(m, full_matrices=True)
    sv = [s[i] for i in range(len(s))]
    ref = max(sv + [mpf(1)])
    r = sum(1 for x in sv if x > tol * ref)
    null = u[:, r:] if r < m.rows else matrix(m.rows, 0)
    return r, null, sv


def unit_columns(m):
    cols = []
    for j in range(m.cols):
        nrm = sqrt(sum(m[i, j] ** 2 for i in range(m.rows)))
        if nrm > 0:
            cols.append([m[i, j] / nrm for i in range(m.rows)])
    out = matrix(m.rows, len(cols))
    for j, col in enumerate(cols):
        for i in range(m.rows):
            out[i, j] = col[i]
    return out


def hstack(a, b):
    out = matrix(a.rows, a.cols + b.cols)
    for i in range(a.rows):
        for j in range(a.cols):
            out[i, j] = a[i, j]
        for j in range(b.cols):
            out[i, a.cols + j] = b[i, j]
    return out


def main():
    path, fault = sys.argv[1], sys.argv[2]
    orders = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    mp.dps = int(sys.argv[4]) if len(sys.argv) > 4 else 40
    tol = mpf(10) ** (-(mp.dps // 2))
    f, c, e = load(path, fault)
    n = f.rows
    basis = matrix(0, n)
    print(f"{path}, observer of {fault}, {mp.dps} digits, rank decisions at {float(tol):.0e}")
    print("order  dim S_j  distance of the outputs to S_j")
    for j in range(1, orders + 1):
        rows = matrix(basis.rows + c.rows, n)
        for i in range(basis.rows):
            for s in range(n):
                rows[i, s] = basis[i, s]
        for i in range(c.rows):
            for s in range(n):
                rows[basis.rows + i, s] = c[i, s]
        _, y, _ = split(rows.T, tol)
        _, null, _ = split(unit_columns(hstack(f * y, e)), tol)
        basis = null.T
        if basis.rows:
            _, z, _ = split(basis.T, tol)
        else:
            z = mp.eye(n)
        cz = c * z if z.cols else matrix(c.rows, 0)
        sv = sorted(float(x) for x in (svd_r(cz, compute_uv=False) if cz.cols else []))
        dist = f"{sv[0]:.1e}" if sv else "0 (S_j is everything)"
        print(f"{j:5d}  {basis.rows:7d}  {dist}", flush=True)


if __name__ == "__main__":
    main()
