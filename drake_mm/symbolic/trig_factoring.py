"""Craig's products from the canonical trig form: taking sines and cosines out of a sum.

The canonical form (`trig_series`) has one sine or cosine of a sum of angles per term.
Robotics texts print longer entries as products, c1 (a2 c2 + a3 c23 − d4 s23): `factor`
takes out the sine and cosine of one angle, or of a sum of two (c23), wherever that
shortens the entry, recursively. Rows are (c, is_sin, k) with k the integer frequencies.
"""


def split(rows, j, l=None):
    """Rows (c, is_sin, k) as P + cos φ · Q + sin φ · R with P, Q, R free of φ = θj (or of
    φ = θj + θl, writing θj = φ − θl), or None when some |k_j| > 1:
    cos(a ± φ) = cos a cos φ ∓ sin a sin φ,  sin(a ± φ) = sin a cos φ ± cos a sin φ."""
    parts = ({}, {}, {})

    def add(part, s, a, c):
        first = next((x for x in a if x), 0)
        if first == 0 and s:
            return   # sin 0
        if first < 0:
            a, c = tuple(-x for x in a), (-c if s else c)
        parts[part][(s, a)] = parts[part].get((s, a), 0.0) + c

    for c, s, k in rows:
        t = k[j]
        if t == 0:
            add(0, s, tuple(k), c)
        elif abs(t) == 1:
            a = [0 if i == j else x for i, x in enumerate(k)]
            if l is not None:
                a[l] -= t
            add(1, s, tuple(a), c)
            add(2, 1 - s, tuple(a), (t if s else -t) * c)
        else:
            return None
    return [[(c, s, list(a)) for (s, a), c in part.items() if c != 0.0] for part in parts]


def factor(rows):
    """Craig's form: (rows, [(is_sin, u, subtree)]) with factors sin/cos(u·θ), u one angle or
    the sum of two (c23), taking out the one that shortens the entry most, recursively
    (cos(j2 + j3 − j5) + cos(j2 + j3 + j5) → 2 cos(j2 + j3) cos j5); nothing else changes."""
    n = len(rows[0][2]) if rows else 0
    best = None
    for j in range(n):
        for l in [None, *range(j + 1, n)]:
            parts = split(rows, j, l)
            if parts is None:
                continue
            cost = sum(map(len, parts))
            if cost < len(rows) and (best is None or cost < best[0]):
                best = (cost, [int(i == j or i == l) for i in range(n)], parts)
    if best is None:
        return rows, []
    _, u, (P, Q, R) = best
    flat, factors = factor(P)
    return flat, factors + [(fn, u, factor(part)) for fn, part in ((0, Q), (1, R)) if part]


__all__ = ["factor", "split"]
