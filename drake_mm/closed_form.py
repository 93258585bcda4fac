"""The models in closed form, as the paper obtains them (Section 5).

The same `ModelTerms` code runs on the plant converted to Drake's symbolic
scalar type, so A(q), S(q), B(q) = J S and M(q) = SᵀDS come out as
expressions in q. Drake does no trigonometric simplification, so each entry
is rewritten as a polynomial in sin q_i, cos q_i and reduced with
sin² = 1 − cos²; that turns, e.g., 9.2 sin²φ + 9.2 cos²φ into 9.2.
"""

import numpy as np
from pydrake.symbolic import Evaluate, Expression, ExpressionKind, Polynomial, Variable, cos, pow, sin

from drake_mm.model import ModelTerms, Robot


class _TrigPolynomial:
    """Rewrites sin(v), cos(v) of variables as fresh indeterminates and back."""

    def __init__(self):
        self.trig = {}   # (kind, variable id) -> (Variable, Expression of the original)

    def _indeterminate(self, kind, var):
        key = (kind, var.get_id())
        if key not in self.trig:
            self.trig[key] = (Variable(f"{kind}_{var.get_name()}"),
                              sin(var) if kind == "s" else cos(var))
        return Expression(self.trig[key][0])

    def rewrite(self, e: Expression) -> Expression:
        kind = e.get_kind()
        if kind in (ExpressionKind.Constant, ExpressionKind.Var):
            return e
        fn, args = e.Unapply()
        if kind in (ExpressionKind.Sin, ExpressionKind.Cos):
            arg = args[0]
            if isinstance(arg, Variable) or (isinstance(arg, Expression) and arg.get_kind() == ExpressionKind.Var):
                var = arg if isinstance(arg, Variable) else next(iter(arg.GetVariables()))
                return self._indeterminate("s" if kind == ExpressionKind.Sin else "c", var)
            return e
        return fn(*[self.rewrite(a) if isinstance(a, Expression) else a for a in args])

    def simplify(self, e: Expression, digits: int = 12) -> Expression:
        """sin² → 1 − cos² until no sine appears squared; coefficients rounded."""
        e = e if isinstance(e, Expression) else Expression(float(e))
        poly = Polynomial(self.rewrite(e))
        pairs = {self.trig[("s", vid)][0].get_id(): self.trig[("c", vid)][0]
                 for (k, vid) in self.trig if k == "s" and ("c", vid) in self.trig}
        terms = {}
        stack = [(m.get_powers(), float(c.Evaluate())) for m, c in poly.monomial_to_coefficient_map().items()]
        while stack:
            powers, coef = stack.pop()
            reducible = next((v for v, k in powers.items() if k >= 2 and v.get_id() in pairs), None)
            if reducible is None:
                key = tuple(sorted((v.get_id(), k) for v, k in powers.items()))
                terms[key] = (powers, terms.get(key, (None, 0.0))[1] + coef)
                continue
            c_var = pairs[reducible.get_id()]
            lower = dict(powers)
            lower[reducible] -= 2
            if lower[reducible] == 0:
                del lower[reducible]
            with_c = dict(lower)
            with_c[c_var] = with_c.get(c_var, 0) + 2
            stack += [(lower, coef), (with_c, -coef)]
        scale = max([abs(c) for _, c in terms.values()] + [1e-300])
        back = {v.get_id(): original for v, original in self.trig.values()}
        out = Expression(0.0)
        for powers, coef in terms.values():
            if abs(coef) <= 1e-13 * scale:
                continue
            coef = float(f"{coef:.{digits}g}")
            term = Expression(coef)
            for v, k in powers.items():
                term = term * (pow(back[v.get_id()], k) if k > 1 else back.get(v.get_id(), Expression(v)))
            out = out + term
        return out


class ClosedFormModel:
    """A(q), S(q), B(q) and M(q) of a robot as symbolic expressions."""

    def __init__(self, robot: Robot):
        self.robot = robot
        plant = robot.plant.ToSymbolic()
        terms = ModelTerms(plant, robot.handles, robot.description)
        context = plant.CreateDefaultContext()
        self.q = np.array([Variable(name) for name in robot.position_names])
        q = np.array([Expression(v) for v in self.q])
        plant.SetPositions(context, q)
        with np.errstate(invalid="ignore"):   # numpy flags object-array products spuriously
            try:
                self._build(terms, context, q)
            except RuntimeError as e:
                if "Division by zero" not in str(e):
                    raise
                from pydrake.multibody.tree import BodyIndex
                bodies = [robot.plant.get_body(BodyIndex(i)) for i in range(1, robot.plant.num_bodies())]
                massless = [b.name() for b in bodies if b.default_mass() == 0.0]
                from drake_mm.description import DescriptionError
                field = "arm_model.file" if robot.description.arm_model is not None else "links"
                raise DescriptionError(robot.description.source, field, f"has massless bodies {massless}: "
                                       "the symbolic (closed-form) model cannot be evaluated with them (Drake "
                                       "divides by the mass); give them a mass, or use the numeric model "
                                       "(drake_mm.model.Robot)") from None

    def _build(self, terms, context, q):
        trig = _TrigPolynomial()
        simplify = np.vectorize(trig.simplify, otypes=[object])
        S = terms.constraint.configuration_kinematics(q)
        self.A = simplify(terms.constraint.constraint_matrix(q))
        self.S = simplify(S)
        self.B = simplify(terms.task_jacobian(context) @ S)
        self.M = simplify(S.T @ terms.mass_matrix(context) @ S)

    def evaluate(self, matrix: np.ndarray, q) -> np.ndarray:
        env = {v: float(x) for v, x in zip(self.q, q)}
        return Evaluate(matrix, env)

    def as_dict(self) -> dict:
        to_str = np.vectorize(str, otypes=[object])
        with np.errstate(invalid="ignore"):
            return {"q": self.robot.position_names, "eta": self.robot.velocity_names,
                    "r": self.robot.task_names,
                    **{name: to_str(getattr(self, name)).tolist() for name in ("A", "S", "B", "M")}}


def dh_table_rows(robot: Robot) -> list[dict]:
    """The DH table in SI units with the joint variable marked, for printing."""
    rows = []
    for i, j in enumerate(robot.description.joints, start=1):
        theta, d = f"{j.theta:.6g}", f"{j.d:.6g}"
        if j.type == "revolute":
            theta = j.name if j.theta == 0 else f"{theta} + {j.name}"
        else:
            d = j.name if j.d == 0 else f"{d} + {j.name}"
        rows.append({"i": i, "name": j.name, "type": j.type, "alpha": j.alpha, "a": j.a,
                     "theta": theta, "d": d})
    return rows


def format_report(robot: Robot, model: ClosedFormModel) -> str:
    lines = [f"Robot {robot.name}: n = {robot.num_positions} positions, k = {robot.num_constraints} "
             f"constraints, n - k = {robot.num_actuators} actuators "
             f"({robot.description.dh_convention} DH, {robot.description.base.kind} base)", "",
             "DH table (SI units; the joint variable adds to theta or d):",
             f"  {'i':>2} {'joint':<10} {'type':<10} {'alpha [rad]':>12} {'a [m]':>8} {'theta [rad]':>20} {'d [m]':>16}"]
    for row in dh_table_rows(robot):
        lines.append(f"  {row['i']:>2} {row['name']:<10} {row['type']:<10} {row['alpha']:>12.6g} "
                     f"{row['a']:>8.6g} {row['theta']:>20} {row['d']:>16}")
    arm = robot.description.arm_model
    if arm is not None:
        lines.append(f"  then the arm file {arm.file} on frame {{{arm.mount_joint}}}: joints "
                     + ", ".join(f"{name} ({kind})" for name, kind in arm.joints))
    lines += ["", f"q   = ({', '.join(robot.position_names)})",
              f"eta = ({', '.join(robot.velocity_names)})", f"r   = ({', '.join(robot.task_names)})"]
    for name, title in (("A", "A(q), constraint matrix (eq. 12): A(q)^T qdot = 0"),
                        ("S", "S(q), configuration kinematic model (eq. 13): qdot = S(q) eta"),
                        ("B", "B(q) = J(q) S(q), posture kinematic model (eq. 6): rdot = B(q) eta"),
                        ("M", "M(q) = S^T D S, reduced mass matrix (eq. 8)")):
        matrix = getattr(model, name)
        lines += ["", f"{title}  [{matrix.shape[0]}x{matrix.shape[1]}]"]
        for i in range(matrix.shape[0]):
            for j in range(matrix.shape[1]):
                if name == "M" and j < i:
                    continue   # symmetric
                lines.append(f"  {name}[{i + 1},{j + 1}] = {matrix[i, j]}")
    return "\n".join(lines)


__all__ = ["ClosedFormModel", "dh_table_rows", "format_report"]
