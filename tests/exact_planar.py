"""An exact reference for mu0 of planar grasps: rational arithmetic, no solver tolerances.

For contacts in a plane with in-plane normals, mu0 is the least mu at which the in-plane
forces f_i admit balance (forces and the moment), sum_i a_i = 1 with a_i = n_i . f_i,
a_i >= beta a_j and |t_i . f_i| <= mu a_i (t_i the normal turned by 90 degrees); out-of-
plane components only add tangential load, so this is the 3-D value. At a rational mu the
feasibility is decided exactly with Fractions by Fourier-Motzkin elimination, and mu0 is
bisected on floats (each a rational) to a relative width of 1e-14. The given float normals
are taken as exact directions of unit length (their rounding, 1e-16, is far below any
tolerance a test checks).
"""

from __future__ import annotations

import math
from fractions import Fraction


def _solve_equalities(rows, rhs, n):
    """Reduced row echelon form: (particular x0, basis of the null space), exactly; None
    where the equalities have no solution."""
    m = [list(r) + [b] for r, b in zip(rows, rhs)]
    pivots, r = [], 0
    for c in range(n):
        p = next((i for i in range(r, len(m)) if m[i][c] != 0), None)
        if p is None:
            continue
        m[r], m[p] = m[p], m[r]
        inv = 1 / m[r][c]
        m[r] = [v * inv for v in m[r]]
        for i in range(len(m)):
            if i != r and m[i][c] != 0:
                f = m[i][c]
                m[i] = [a - f * b for a, b in zip(m[i], m[r])]
        pivots.append(c)
        r += 1
    if any(all(v == 0 for v in row[:n]) and row[n] != 0 for row in m):
        return None
    free = [c for c in range(n) if c not in pivots]
    x0 = [Fraction(0)] * n
    for i, c in enumerate(pivots):
        x0[c] = m[i][n]
    basis = []
    for f in free:
        v = [Fraction(0)] * n
        v[f] = Fraction(1)
        for i, c in enumerate(pivots):
            v[c] = -m[i][f]
        basis.append(v)
    return x0, basis


def _feasible(rows):
    """Whether some z satisfies every row (g0 + g . z >= 0), by Fourier-Motzkin."""
    while rows and len(rows[0]) > 1:
        pos = [r for r in rows if r[-1] > 0]
        neg = [r for r in rows if r[-1] < 0]
        out = [r[:-1] for r in rows if r[-1] == 0]
        for p in pos:
            for q in neg:
                wp, wq = -q[-1], p[-1]
                out.append([wp * a + wq * b for a, b in zip(p[:-1], q[:-1])])
        rows = _dedupe(out)
    return all(r[0] >= 0 for r in rows)


def _dedupe(rows):
    seen, kept = set(), []
    for r in rows:
        scale = max(abs(v) for v in r) or Fraction(1)
        key = tuple(v / scale for v in r)
        if key not in seen:
            seen.add(key)
            kept.append(r)
    return kept


def exact_planar_mu0(points, normals, beta) -> float:
    """mu0 of contacts ``points`` (k, 2) with inward ``normals`` (k, 2), as floats (exact inputs)."""
    p = [[Fraction(float(v)) for v in row] for row in points]
    nn = [[Fraction(float(v)) for v in row] for row in normals]
    b = Fraction(float(beta))
    k = len(p)
    n = 2 * k
    balance = []
    for axis in range(2):
        balance.append([Fraction(1) if j % 2 == axis else Fraction(0) for j in range(n)])
    moment = [Fraction(0)] * n
    for i in range(k):
        moment[2 * i], moment[2 * i + 1] = -p[i][1], p[i][0]
    balance.append(moment)
    total = [Fraction(0)] * n
    for i in range(k):
        total[2 * i], total[2 * i + 1] = nn[i][0], nn[i][1]
    solution = _solve_equalities(balance + [total], [0, 0, 0, 1], n)
    if solution is None:  # no internal force has a positive total load
        return math.inf
    x0, basis = solution

    def affine(row):  # a row on f -> (constant, coefficients on z)
        return [sum(a * c for a, c in zip(row, x0))] + [sum(a * c for a, c in zip(row, v)) for v in basis]

    def along(i, d):
        row = [Fraction(0)] * n
        row[2 * i], row[2 * i + 1] = d[0], d[1]
        return row

    load = [[x - b * y for x, y in zip(along(i, nn[i]), along(j, nn[j]))]
            for i in range(k) for j in range(k) if i != j]
    positive = [along(i, nn[i]) for i in range(k)]
    fixed = [affine(r) for r in load + positive]

    def feasible(mu: Fraction) -> bool:
        rows = list(fixed)
        for i in range(k):
            t = [-nn[i][1], nn[i][0]]
            for s in (1, -1):  # mu a_i - s t_i . f >= 0
                rows.append(affine([mu * a - s * c for a, c in zip(along(i, nn[i]), along(i, t))]))
        return _feasible(rows)

    hi = 1e10
    if not feasible(Fraction(hi)):
        return math.inf
    if feasible(Fraction(0)):
        return 0.0
    lo = 0.0
    while hi - lo > 1e-14 * hi:
        mid = 0.5 * (lo + hi)
        if feasible(Fraction(mid)):
            hi = mid
        else:
            lo = mid
    return hi
