"""Printing the closed-form model: text for reading, LaTeX for papers, strings for JSON.

A `TrigSeries` prints as robotics texts write it: a constant, then one sine or cosine
of a sum of angles per term (`0.00252 cos(theta5)`, `-0.15 sin(theta3 + theta4)`),
terms grouped under each power of the other atoms (`tan(delta)^2 (...)`). Text and
LaTeX round coefficients to `digits` significant digits; JSON keeps 17 (exact
doubles) and Python syntax (`*`, `**`), so `sympy.sympify` reads it back.
"""

import re

import numpy as np

from drake_mm.symbolic.closed_form import MATRICES, SYMMETRIC, dh_table_rows
from drake_mm.symbolic.trig_factoring import factor
from drake_mm.symbolic.trig_series import TrigSeries

_GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa", "lambda",
          "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi", "psi", "omega"}


class _Style:
    """The syntax of one output: how numbers, products, functions and names look."""

    def __init__(self, kind: str, digits: int, names: list[str], atom_names: list[str]):
        self.kind, self.digits = kind, digits
        self.names = [latex_name(n) for n in names] if kind == "latex" else names
        self.atoms = [_latex_atom(a) for a in atom_names] if kind == "latex" else atom_names
        self.times = {"text": " ", "json": "*", "latex": " "}[kind]

    def number(self, x: float) -> str:
        if self.kind == "json":
            return repr(float(x))
        text = f"{x:.{self.digits}g}"
        if self.kind == "latex" and "e" in text:
            mantissa, exponent = text.split("e")
            text = f"{mantissa} \\cdot 10^{{{int(exponent)}}}"
        return text

    def angle_sum(self, k: list[int]) -> str:
        parts = []
        for ki, name in zip(k, self.names):
            if ki == 0:
                continue
            magnitude = "" if abs(ki) == 1 else f"{abs(ki)}{'*' if self.kind == 'json' else ' '}"
            parts.append(("- " if ki < 0 else "+ ") + magnitude + name)
        text = " ".join(parts)
        return text[2:] if text.startswith("+ ") else "-" + text[2:]

    def function(self, fn: str, argument: str, power: int = 1) -> str:
        if self.kind == "latex":
            raised = f"^{{{power}}}" if power != 1 else ""
            return f"\\{fn}{raised}{{\\left({argument} \\right)}}"
        return f"{fn}({argument})" + (f"**{power}" if power != 1 else "")

    def monomial(self, exponents: list[int]) -> str:
        factors = []
        for e, name in zip(exponents, self.atoms):
            if e:
                power = "" if e == 1 else (f"**{e}" if self.kind == "json" else f"^{{{e}}}" if self.kind == "latex"
                                           else f"^{e}")
                factors.append(f"{name}{power}" if not (self.kind == "latex" and "(" in name and power)
                               else f"\\left({name}\\right){power}")
        return self.times.join(factors)


def _signed_terms(terms: list[str]) -> str:
    text = ""
    for t in terms:
        if t.startswith("-"):
            text += (" - " if text else "-") + t[1:].lstrip()
        else:
            text += (" + " if text else "") + t
    return text or "0"


def format_series(series: TrigSeries, kind: str = "text", digits: int = 6, max_terms: int = 0,
                  factored: bool = False) -> tuple[str, int]:
    """The series as a string ("text", "latex" or "json"), and how many terms were left out
    (beyond `max_terms`, the smallest |coefficient| first; 0 keeps all). `factored` takes the
    sines and cosines of an angle or a sum of two out where that shortens the entry
    (`trig_factoring.factor`); its
    cut-off counts the printed (top-level) terms and keeps the first ones."""
    style = _Style(kind, digits, [v.get_name() for v in series.basis.angles], [str(a) for a in series.basis.atoms])
    rows = series.decoded()
    left_out = 0
    if max_terms and len(rows) > max_terms and not factored:
        keep = sorted(range(len(rows)), key=lambda i: -abs(rows[i][0]))[:max_terms]
        left_out = len(rows) - max_terms
        rows = [rows[i] for i in sorted(keep)]
    groups: dict[tuple, list] = {}
    for c, s, k, m in rows:
        groups.setdefault(tuple(m), []).append((c, s, k))
    out = []
    for m, group in groups.items():
        monomial = style.monomial(list(m))
        if factored:
            inner = _tree_terms(style, factor(group))
            if monomial and len(inner) == 1 and inner[0].lstrip("-") == "1":
                inner = [inner[0][:-1]]   # ±monomial alone
        else:
            inner = [_term(style, c, s, k, bare=bool(monomial) and len(group) == 1) for c, s, k in group]
        if not monomial:
            out += inner
        elif len(group) == 1:
            t = inner[0]
            sign, t = ("-", t[1:]) if t.startswith("-") else ("", t)
            out.append(sign + (f"{t}{style.times}{monomial}" if t else monomial))
        elif kind == "latex":   # the atom last: SymPy's parser reads "\tan{(x)} (y)" as tan(x·y)
            out.append(f"\\left({_signed_terms(inner)}\\right) {monomial}")
        else:
            out.append(f"{monomial}{style.times}({_signed_terms(inner)})")
    if factored and max_terms and len(out) > max_terms:   # the cut-off on the printed terms
        left_out, out = len(out) - max_terms, out[:max_terms]
    text = _signed_terms(out)
    if left_out:
        text += " + ..." if kind == "text" else " + \\dots" if kind == "latex" else ""
    return text, left_out


def _term(style, c, s, k, bare=False):
    """One term c·trig(k·θ); with `bare`, a coefficient of ±1 and a constant trig print as ''."""
    if not any(k):
        return ("-" if c < 0 else "") + ("" if bare and abs(c) == 1.0 else style.number(abs(c)))
    trig = style.function("sin" if s else "cos", style.angle_sum(k))
    if abs(c) == 1.0:
        return ("-" if c < 0 else "") + trig
    return ("-" if c < 0 else "") + style.number(abs(c)) + style.times + trig


def _tree_terms(style, tree) -> list[str]:
    """The printed terms of a factored tree, each product's factors in joint order
    (cos(theta3 + j1) cos(j2 + j3) sin(j4)), as Craig orders c1 c23 s4."""
    return [_render(style, *t) for t in _tree_products(style, tree)]


def _tree_products(style, tree):
    """[(negative, coefficient text, group text, [(joint index, factor text)])] of a tree."""
    rows, factors = tree
    out = []
    for c, s, k in rows:
        if not any(k):
            out.append((c < 0, style.number(abs(c)), "", []))
        else:
            trig = style.function("sin" if s else "cos", style.angle_sum(k))
            out.append((c < 0, "" if abs(c) == 1.0 else style.number(abs(c)), "", [(_first(k), trig)]))
    for fn, u, sub in factors:
        factor = (_first(u), style.function("sin" if fn else "cos", style.angle_sum(u)))
        inner = _tree_products(style, sub)
        if len(inner) == 1:
            negative, coefficient, group, rest = inner[0]
            out.append((negative, "" if coefficient == "1" else coefficient, group, rest + [factor]))
        else:
            out.append((False, "", _signed_terms([_render(style, *t) for t in inner]), [factor]))
    return out


def _first(k) -> int:
    return next(i for i, x in enumerate(k) if x)


def _render(style, negative, coefficient, group, factors) -> str:
    trig = [text for _, text in sorted(factors, key=lambda f: f[0])]
    if group:   # text: the factors, then the group; LaTeX: the group first (SymPy's parser, as above)
        group = f"\\left({group}\\right)" if style.kind == "latex" else f"({group})"
        parts = [coefficient, group, *trig] if style.kind == "latex" else [coefficient, *trig, group]
    else:
        parts = [coefficient, *trig]
    return ("-" if negative else "") + (style.times.join(p for p in parts if p) or "1")


def latex_name(name: str) -> str:
    """theta3 → \\theta_{3}, j1 → j_{1}, delta → \\delta; other names upright."""
    match = re.fullmatch(r"([A-Za-z]+)_?(\d*)", name)
    if not match:
        return "\\mathrm{" + name.replace("_", "\\_") + "}"
    letters, index = match.groups()
    head = f"\\{letters}" if letters in _GREEK else letters if len(letters) == 1 else f"\\mathrm{{{letters}}}"
    return head + (f"_{{{index}}}" if index else "")


def _latex_atom(text: str) -> str:
    match = re.fullmatch(r"(sin|cos|tan)\((\w+)\)", text)
    if match:
        return f"\\{match.group(1)}{{\\left({latex_name(match.group(2))} \\right)}}"
    return latex_name(text) if re.fullmatch(r"\w+", text) else "\\mathrm{" + text.replace("_", "\\_") + "}"


TITLES = {"A": "A(q), constraint matrix (eq. 12): A(q)^T qdot = 0",
          "S": "S(q), configuration kinematic model (eq. 13): qdot = S(q) eta",
          "B": "B(q) = J(q) S(q), posture kinematic model (eq. 6): rdot = B(q) eta",
          "D": "D(q), mass matrix (eq. 7)",
          "M": "M(q) = S^T D S, reduced mass matrix (eq. 8)",
          "g": "g(q), gravity vector (eq. 7)"}


def _entries(model, name):
    """(i, j, series) of the entries to print: nonzero ones, the upper triangle if symmetric;
    of a model derived for `entries`, those asked for (zero or not)."""
    matrix = getattr(model, name)
    if matrix is None:
        return []
    if model.entries is not None:
        return [(i, j, matrix[i, j]) for n, i, j in model.entries if n == name]
    return [(i, j, matrix[i, j]) for i in range(matrix.shape[0]) for j in range(matrix.shape[1])
            if len(matrix[i, j]) and not (name in SYMMETRIC and j < i)]


def _sections(model):
    """(name, entries) of each matrix with a section (every one for a whole model, those asked for with
    `entries`): its entries to print, or None where the matrix was not derived."""
    for name in MATRICES:
        if model.entries is None or any(n == name for n, _, _ in model.entries):
            yield name, None if getattr(model, name) is None else _entries(model, name)


def _shape_note(model, name) -> str:
    rows, cols = getattr(model, name).shape
    note = f"[{rows}x{cols}]"
    if model.entries is not None:
        return note + "; only the entries asked for (--entries)"
    if name in SYMMETRIC:
        note += f"; symmetric, so only the upper triangle is printed ({name}[j,i] = {name}[i,j])"
    return note + "; entries not listed are 0"


def format_report(robot, model, digits: int = 6, max_terms: int = 8, factored: bool = False) -> str:
    """The readable text: robot summary, DH table, symbols, then A, S, B, D, M, g entry by entry."""
    d = robot.description
    lines = [f"Robot {robot.name}: n = {robot.num_positions} positions, k = {robot.num_constraints} "
             f"constraints, n - k = {robot.num_actuators} actuators ({d.dh_convention} DH, {d.base.kind} base, "
             f"task {d.task.kind})", "",
             "DH table (SI units; the joint variable adds to theta if revolute, to d if prismatic):",
             f"  {'i':>2} {'joint':<10} {'type':<10} {'alpha [rad]':>12} {'a [m]':>8} {'theta [rad]':>20} "
             f"{'d [m]':>16}"]
    for row in dh_table_rows(robot):
        theta, dd = f"{row['theta']:.6g}", f"{row['d']:.6g}"
        var = row["name"]
        if row["variable"] == "theta":
            theta = var if row["theta"] == 0 else f"{theta} + {var}"
        else:
            dd = var if row["d"] == 0 else f"{dd} + {var}"
        lines.append(f"  {row['i']:>2} {row['name']:<10} {row['type']:<10} {row['alpha']:>12.6g} "
                     f"{row['a']:>8.6g} {theta:>20} {dd:>16}")
    if d.arm_model is not None:
        lines.append(f"  then the arm file {d.arm_model.file} on frame {{{d.arm_model.mount_joint}}}: joints "
                     + ", ".join(f"{name} ({kind})" for name, kind in d.arm_model.joints))
    if model.massless_bodies:
        lines.append(f"  massless bodies {model.massless_bodies}: taken as the limit of mass -> 0")
    if model.lumped.bodies != model.lumped.plant.num_bodies() - 1:
        lines.append(f"  {model.lumped.bodies} bodies, {model.lumped.plant.num_bodies() - 1} once the welded ones "
                     "are lumped into the body their joint moves (exact: welds are rigid)")
    names = model.names
    lines += ["", f"q   = ({', '.join(names['q'])})", f"eta = ({', '.join(names['eta'])})",
              f"r   = ({', '.join(names['r'])})",
              f"Coefficients in SI units to {digits} significant digits; " + (
                  "sines and cosines of single angles factored out where that shortens an entry (--factored)."
                  if factored else "each term one sine or cosine of a sum of angles.")]
    cut = []
    for name, entries in _sections(model):
        if entries is None:
            lines += ["", f"{TITLES[name]}: not derived; {model.left_out}"]
            continue
        lines += ["", f"{TITLES[name]}  {_shape_note(model, name)}" if entries else f"{TITLES[name]}: {name} = 0"]
        for i, j, series in entries:
            text, left_out = format_series(series, "text", digits, max_terms, factored)
            label = f"{name}[{i + 1}]" if name == "g" else f"{name}[{i + 1},{j + 1}]"
            if left_out:
                text += (f"   ({left_out} more terms left out)" if factored
                         else f"   ({left_out} more of {len(series)} terms left out)")
                cut.append((label, left_out))
            lines.append(f"  {label} = {text}")
    if cut:
        lines += ["", f"Left out: {sum(n for _, n in cut)} terms in {len(cut)} entries ("
                  + ", ".join(label for label, _ in cut[:6]) + (", ..." if len(cut) > 6 else "")
                  + f"): beyond --max-terms {max_terms}, "
                  + ("the last printed terms" if factored else "the smallest |coefficients| first")
                  + "; --max-terms 0 prints every term, --json always does."]
    return "\n".join(lines)


def format_latex(robot, model, digits: int = 6, max_terms: int = 0, factored: bool = False) -> str:
    """LaTeX (amsmath align*), one environment per matrix, entry by entry."""
    names = model.names
    symbols = ", ".join(latex_name(n) for n in names["q"])
    out = [f"% drake-mm model {robot.name}: closed-form model, q = ({symbols}); SI units, "
           f"{digits} significant digits"]
    for name, entries in _sections(model):
        if entries is None:
            out += ["", f"% {TITLES[name]}: not derived; {model.left_out}"]
            continue
        out += ["", f"% {TITLES[name]} {_shape_note(model, name)}"]
        if not entries:
            out.append(f"% {name} = 0")
            continue
        out.append("\\begin{align*}")
        for n, (i, j, series) in enumerate(entries):
            text, left_out = format_series(series, "latex", digits, max_terms, factored)
            index = f"{i + 1}" if name == "g" else f"{i + 1},{j + 1}"
            end = " \\\\" if n + 1 < len(entries) else ""
            note = f"  % {left_out} more terms left out" if left_out else ""
            out.append(f"  {name}_{{{index}}} &= {text}{end}{note}")
        out.append("\\end{align*}")
    return "\n".join(out)


def as_json(robot, model) -> dict:
    """Everything, full precision and every term, entries in Python/SymPy syntax (null: not derived)."""
    d = robot.description
    to_str = np.vectorize(lambda s: None if s is None else format_series(s, "json")[0], otypes=[object])

    def matrix(name):
        value = getattr(model, name)
        return None if value is None else to_str(value[:, 0] if name == "g" else value).tolist()
    return {"robot": robot.name, "dh_convention": d.dh_convention, "base_kind": d.base.kind,
            "task_kind": d.task.kind, "dh_table": dh_table_rows(robot), **model.names,
            "massless_bodies": model.massless_bodies,
            "bodies": {"in_plant": model.lumped.bodies, "lumped": model.lumped.plant.num_bodies() - 1},
            # null: not derived (a matrix: `left_out` says why; an entry: not among `entries`).
            "entries": None if model.entries is None else [
                f"{n}[{i + 1}]" if n == "g" else f"{n}[{i + 1},{j + 1}]" for n, i, j in model.entries],
            "left_out": model.left_out or None,
            **{name: matrix(name) for name in MATRICES}}


__all__ = ["as_json", "format_latex", "format_report", "format_series", "latex_name"]
