"""Trigonometric polynomials in joint angles: the canonical form of the closed-form model.

Every entry of A, S, B = J S, D and M = SᵀDS of a chain of revolute and prismatic
joints is a polynomial in "atoms" (prismatic coordinates, and anything else such as
tan δ of a steering angle) whose coefficients are trigonometric polynomials in the
joint angles θ. Written with the product-to-sum identities as

    Σ_m atoms^m · Σ_k (a_mk cos(k·θ) + b_mk sin(k·θ)),   k ∈ ℤⁿ, first nonzero k_i > 0,

that form is unique: sin²θ + cos²θ = 1 and every angle-sum identity hold by
construction, so 9.2 sin²φ + 9.2 cos²φ comes out as 9.2, and each term is one sine or
cosine of a sum of angles (cos(θ2 + θ3), not cos θ2 cos θ3 − sin θ2 sin θ3), as Craig
and Spong print them. `TrigSeries.from_expression` reads a Drake symbolic Expression
(a DAG; shared subtrees are converted once) into this form.
"""

import numpy as np
from pydrake.symbolic import Evaluate, Expression, ExpressionKind, Variable

_BITS = 5                  # one frequency digit k_i + 16 (|k_i| ≤ 15) or one atom exponent
_BASE = 1 << _BITS
_HALF = _BASE >> 1
_MAX_VARIABLES = 12        # 60 bits of an int64 code


class TrigBasis:
    """The variables of a series: joint angles (in trig functions), atoms (in powers) and
    vanishing variables (set to 0, e.g. the stand-in mass of a massless body).

    A frequency vector k is stored as one int64, digit i = k_i + 16 in base 32, so sums
    and differences of frequencies are integer sums; atom exponents likewise (base 32).
    """

    def __init__(self, angles: list[Variable], vanishing: list[Variable] = ()):
        self.angles = list(angles)
        if len(self.angles) > _MAX_VARIABLES:
            raise ValueError(f"closed form: at most {_MAX_VARIABLES} joint angles, got {len(self.angles)}")
        self._angle_index = {v.get_id(): i for i, v in enumerate(self.angles)}
        self._vanishing = {v.get_id() for v in vanishing}
        self.zero = sum(_HALF << (_BITS * i) for i in range(len(self.angles)))
        self.atoms: list[Expression] = []   # the polynomial atoms, in order of first use
        self._atom_index: dict[str, int] = {}

    def frequency(self, k) -> int:
        n = len(self.angles)
        return sum((int(k[i]) + _HALF) << (_BITS * (n - 1 - i)) for i in range(n))

    def decode_frequencies(self, codes: np.ndarray) -> np.ndarray:
        """(terms × angles) integer frequencies of the codes."""
        shifts = _BITS * np.arange(len(self.angles) - 1, -1, -1, dtype=np.int64)
        return ((np.asarray(codes, np.int64)[:, None] >> shifts) & (_BASE - 1)) - _HALF

    def decode_monomials(self, codes: np.ndarray) -> np.ndarray:
        shifts = _BITS * np.arange(len(self.atoms), dtype=np.int64)
        return (np.asarray(codes, np.int64)[:, None] >> shifts) & (_BASE - 1)

    def atom(self, e: Expression) -> int:
        """The monomial code of atom e (registered on first use; keyed by its text)."""
        key = str(e)
        if key not in self._atom_index:
            if len(self.atoms) == _MAX_VARIABLES:
                raise ValueError(f"closed form: more than {_MAX_VARIABLES} non-trigonometric atoms")
            self._atom_index[key] = len(self.atoms)
            self.atoms.append(e)
        return 1 << (_BITS * self._atom_index[key])

    def angle_index(self, var: Variable):
        return self._angle_index.get(var.get_id())

    def is_vanishing(self, var: Variable) -> bool:
        return var.get_id() in self._vanishing


class TrigSeries:
    """Σ c · atoms^m · (cos|sin)(k·θ), as arrays: is_sin s, frequency code k, monomial code m,
    coefficient c (one entry per distinct (s, k, m), k normalized)."""

    __slots__ = ("basis", "s", "k", "m", "c", "kmax", "mmax")

    def __init__(self, basis: TrigBasis, s=(), k=(), m=(), c=(), kmax=0, mmax=0):
        self.basis = basis
        self.s, self.k = np.asarray(s, np.int8), np.asarray(k, np.int64)
        self.m, self.c = np.asarray(m, np.int64), np.asarray(c, np.float64)
        self.kmax, self.mmax = kmax, mmax   # max |k_i| and atom exponent (the overflow guard)

    @classmethod
    def constant(cls, basis, c: float) -> "TrigSeries":
        return cls(basis, [0], [basis.zero], [0], [float(c)]) if c != 0.0 else cls(basis)

    @classmethod
    def term(cls, basis, is_sin: int, k_code: int, m_code: int, c: float, kmax: int, mmax: int) -> "TrigSeries":
        return cls._normalized(basis, np.array([is_sin]), np.array([k_code]), np.array([m_code]),
                               np.array([float(c)]), kmax, mmax)

    @classmethod
    def _normalized(cls, basis, s, k, m, c, kmax, mmax):
        """cos(−x) = cos x, sin(−x) = −sin x, sin 0 = 0; equal keys summed, zeros dropped."""
        if kmax >= _HALF or mmax >= _BASE:   # a digit would carry into its neighbour
            raise ValueError(f"closed form: a frequency above {_HALF - 1} or a power above {_BASE - 1} "
                             "in an intermediate product; the series encoding cannot hold it")
        zero = basis.zero
        flip = k < zero
        k = np.where(flip, 2 * zero - k, k)
        c = np.where(flip & (s == 1), -c, c)
        keep = ~((k == zero) & (s == 1)) & (c != 0.0)
        s, k, m, c = s[keep], k[keep], m[keep], c[keep]
        if len(c) > 1:
            order = np.lexsort((s, m, k))
            s, k, m, c = s[order], k[order], m[order], c[order]
            start = np.concatenate([[True], (k[1:] != k[:-1]) | (m[1:] != m[:-1]) | (s[1:] != s[:-1])])
            idx = np.flatnonzero(start)
            s, k, m, c = s[idx], k[idx], m[idx], np.add.reduceat(c, idx)
            nz = c != 0.0
            s, k, m, c = s[nz], k[nz], m[nz], c[nz]
        # The bounds of the result itself (cancellations lower them), for the next product.
        kmax = int(np.max(np.abs(basis.decode_frequencies(k)), initial=0)) if len(k) else 0
        mmax = int(np.max(basis.decode_monomials(m), initial=0)) if len(m) and basis.atoms else 0
        return cls(basis, s, k, m, c, kmax, mmax)

    def __len__(self) -> int:
        return len(self.c)

    def is_constant(self) -> bool:
        return bool(np.all((self.k == self.basis.zero) & (self.m == 0)))

    def constant_value(self) -> float:
        return float(self.c.sum())

    def __add__(self, other: "TrigSeries") -> "TrigSeries":
        if not len(other):
            return self
        if not len(self):
            return other
        return TrigSeries._normalized(self.basis, np.concatenate([self.s, other.s]), np.concatenate([self.k, other.k]),
                                      np.concatenate([self.m, other.m]), np.concatenate([self.c, other.c]),
                                      max(self.kmax, other.kmax), max(self.mmax, other.mmax))

    def scaled(self, a: float) -> "TrigSeries":
        if a == 0.0:
            return TrigSeries(self.basis)
        return TrigSeries(self.basis, self.s, self.k, self.m, a * self.c, self.kmax, self.mmax)

    def __mul__(self, other: "TrigSeries") -> "TrigSeries":
        """Product-to-sum on every pair of terms, vectorized:
        cos a cos b = ½[cos(a−b) + cos(a+b)], sin a sin b = ½[cos(a−b) − cos(a+b)],
        sin a cos b = ½[sin(a+b) + sin(a−b)], cos a sin b = ½[sin(a+b) − sin(a−b)]."""
        if not len(self) or not len(other):
            return TrigSeries(self.basis)
        zero = self.basis.zero
        s1, s2 = self.s[:, None], other.s[None, :]
        k1, k2 = self.k[:, None], other.k[None, :]
        m = (self.m[:, None] + other.m[None, :]).ravel()
        c = 0.5 * (self.c[:, None] * other.c[None, :])
        plus, minus = (k1 + k2 - zero).ravel(), (k1 - k2 + zero).ravel()
        s_out = (s1 ^ s2).ravel()                       # sin·cos → sin, else cos
        c_plus = np.where((s1 == 1) & (s2 == 1), -c, c).ravel()
        c_minus = np.where((s1 == 0) & (s2 == 1), -c, c).ravel()
        return TrigSeries._normalized(self.basis, np.concatenate([s_out, s_out]), np.concatenate([plus, minus]),
                                      np.concatenate([m, m]), np.concatenate([c_plus, c_minus]),
                                      self.kmax + other.kmax, self.mmax + other.mmax)

    def power(self, n: int) -> "TrigSeries":
        result, base = TrigSeries.constant(self.basis, 1.0), self
        while n:
            if n & 1:
                result = result * base
            n >>= 1
            if n:
                base = base * base
        return result

    def pruned(self, tolerance: float) -> "TrigSeries":
        """Drops the terms with |c| ≤ tolerance (round-off of cancelled terms)."""
        keep = np.abs(self.c) > tolerance
        return TrigSeries(self.basis, self.s[keep], self.k[keep], self.m[keep], self.c[keep], self.kmax, self.mmax)

    def max_abs(self) -> float:
        return float(np.max(np.abs(self.c), initial=0.0))

    def decoded(self):
        """[(c, is_sin, k list, atom exponents)], in a stable reading order: constants first,
        then by the number of angles in the sum, the angles' order, the atoms."""
        K = self.basis.decode_frequencies(self.k).tolist()
        Mx = self.basis.decode_monomials(self.m).tolist()
        rows = [(float(c), int(s), k, mx) for c, s, k, mx in zip(self.c, self.s, K, Mx)]
        return sorted(rows, key=lambda r: (r[3], sum(1 for x in r[2] if x), [-abs(x) for x in r[2]],
                                           r[2], r[1]))

    def evaluate(self, q_angles: np.ndarray, atom_values: np.ndarray) -> float:
        if not len(self):
            return 0.0
        angle = self.basis.decode_frequencies(self.k) @ np.asarray(q_angles, float)
        trig = np.where(self.s == 1, np.sin(angle), np.cos(angle))
        powers = np.prod(np.asarray(atom_values, float)[None, :] ** self.basis.decode_monomials(self.m), axis=1)
        return float(np.sum(self.c * trig * powers))

    @classmethod
    def from_expression(cls, basis: TrigBasis, e, memo: dict | None = None) -> "TrigSeries":
        return _Reader(basis, {} if memo is None else memo).read(e)


class _Reader:
    """Drake Expression → TrigSeries, memoized by the expression's text: Drake's expressions
    share subtrees (a DAG whose printed tree is exponentially larger), and pydrake's hash
    is not structural, so equal subtrees are found by their (cheap, C++) string."""

    def __init__(self, basis, memo):
        self.basis = basis
        self.memo = memo

    def read(self, e) -> TrigSeries:
        if not isinstance(e, Expression):
            return TrigSeries.constant(self.basis, float(e))
        key = e.to_string()
        value = self.memo.get(key)
        if value is None:
            value = self.memo[key] = self._convert(e)
        return value

    def _convert(self, e: Expression) -> TrigSeries:
        b, kind = self.basis, e.get_kind()
        if kind == ExpressionKind.Constant:
            return TrigSeries.constant(b, e.Evaluate())
        if kind == ExpressionKind.Var:
            var = next(iter(e.GetVariables()))
            if b.is_vanishing(var):
                return TrigSeries(b)
            return TrigSeries.term(b, 0, b.zero, b.atom(e), 1.0, 0, 1)
        _, args = e.Unapply()
        if kind == ExpressionKind.Add:
            out = TrigSeries.constant(b, args[0])
            for a in args[1:]:
                out = out + self.read(a)
            return out
        if kind == ExpressionKind.Mul:
            out = TrigSeries.constant(b, args[0])
            for a in args[1:]:
                out = out * self.read(a)
            return out
        if kind == ExpressionKind.Div:
            if args[0].get_kind() == ExpressionKind.Constant and args[0].Evaluate() == 0.0:
                return TrigSeries(b)   # 0/x = 0 (also as a vanishing mass μ → 0 in x)
            den = self.read(args[1])
            if den.is_constant() and den.constant_value() != 0.0:
                return self.read(args[0]).scaled(1.0 / den.constant_value())
            return self.read(args[0]) * self._atom(Expression(1.0) / args[1])
        if kind == ExpressionKind.Pow:
            exponent = args[1].Evaluate() if args[1].get_kind() == ExpressionKind.Constant else None
            if exponent is not None and exponent == int(exponent) and exponent >= 0:
                return self.read(args[0]).power(int(exponent))
            return self._atom(e)
        if kind in (ExpressionKind.Sin, ExpressionKind.Cos):
            linear = self._angle_sum(args[0])
            if linear is not None:
                k, offset = linear
                code, is_sin = b.frequency(k), kind == ExpressionKind.Sin
                # sin(kθ + c) = sin kθ cos c + cos kθ sin c;  cos(kθ + c) = cos kθ cos c − sin kθ sin c
                kmax = int(np.max(np.abs(k), initial=0))
                main = TrigSeries.term(b, int(is_sin), code, 0, np.cos(offset), kmax, 0)
                other = TrigSeries.term(b, int(not is_sin), code, 0, np.sin(offset) if is_sin else -np.sin(offset),
                                        kmax, 0)
                return main + other
        return self._atom(e)

    def _atom(self, e: Expression) -> TrigSeries:
        return TrigSeries.term(self.basis, 0, self.basis.zero, self.basis.atom(e), 1.0, 0, 1)

    def _angle_sum(self, e):
        """(k, c) if e = k·θ + c with integer k, else None."""
        k = np.zeros(len(self.basis.angles))
        offset = 0.0
        stack = [(e, 1.0)]
        while stack:
            x, scale = stack.pop()
            if not isinstance(x, Expression):
                offset += scale * float(x)
                continue
            kind = x.get_kind()
            if kind == ExpressionKind.Constant:
                offset += scale * x.Evaluate()
            elif kind == ExpressionKind.Var:
                i = self.basis.angle_index(next(iter(x.GetVariables())))
                if i is None:
                    return None
                k[i] += scale
            elif kind == ExpressionKind.Add:
                stack += [(a, scale) for a in x.Unapply()[1]]
            elif kind == ExpressionKind.Mul and len(x.Unapply()[1]) == 2:
                c, rest = x.Unapply()[1]
                stack.append((rest, scale * float(c)))
            else:
                return None
        rounded = np.round(k)
        if np.max(np.abs(k - rounded), initial=0.0) > 1e-12 or np.max(np.abs(rounded), initial=0) >= _HALF:
            return None
        return rounded.astype(int), offset


def evaluate_atoms(basis: TrigBasis, env: dict) -> np.ndarray:
    """The atoms' values for a Drake environment {Variable: float}."""
    return np.array([float(Evaluate(np.array([a]), env)[0, 0]) for a in basis.atoms])


__all__ = ["TrigBasis", "TrigSeries", "evaluate_atoms"]
