"""The models in closed form, as the paper obtains them (Section 5).

The same `PlantModel` code runs on the plant converted to Drake's symbolic scalar
type, so A(q), S(q), J(q), D(q) and g(q) come out as expressions in q; each entry is
then read into its canonical trigonometric form (`trig_series`), and B = J S and
M = SᵀDS are formed in that form. Printing is in `closed_form_print`.

Massless bodies (a URDF's root link, a tool frame's link) are fine numerically but
not symbolically: Drake sums the spatial inertias of each mobilized body starting
from zero mass and divides by the running total mass (`SpatialInertia::operator+=`,
called from `MultibodyTree::CalcFrameBodyPoses`); for double it replaces 0/0 by an
arithmetic mean, for symbolic scalars it cannot test for zero and throws "Division
by zero". So each massless body gets a symbolic mass μ in the symbolic context, and
the model is taken at μ = 0: D is linear in each body's mass, and the only terms
that divide by μ have an exact zero numerator (0/μ = 0).
"""

import time

import numpy as np
from pydrake.multibody.tree import BodyIndex
from pydrake.symbolic import Expression, Variable

from drake_mm.description.types import DescriptionError
from drake_mm.model.robot import Robot
from drake_mm.model.plant_model import PlantModel
from drake_mm.symbolic.trig_series import TrigBasis, TrigSeries, evaluate_atoms

MATRICES = ("A", "S", "B", "D", "M", "g")
# Drake's symbolic mass matrix grows with the bodies on the chain: the PUMA (8 bodies) takes
# ~0.4 s, TIAGo from its URDF (80, a head and hand held) did not finish in 5 minutes.
MAX_SYMBOLIC_BODIES = 40
SYMMETRIC = ("D", "M")


class ClosedFormModel:
    """A(q), S(q), B(q) = J S, D(q), M(q) = SᵀDS and g(q) of a robot in closed form.

    Each attribute is an object array of `TrigSeries` (g a column); `evaluate(name, q)`
    gives the numbers, `seconds` how long the derivation took.
    """

    def __init__(self, robot: Robot):
        start = time.perf_counter()
        self.robot = robot
        if robot.plant.num_bodies() - 1 > MAX_SYMBOLIC_BODIES:
            raise DescriptionError(robot.description.source, "", f"has {robot.plant.num_bodies() - 1} bodies, more "
                                   f"than the {MAX_SYMBOLIC_BODIES} a closed form is derived for in reasonable time; "
                                   "use the numeric model (drake_mm.load_robot(...).mass_matrix(q), ...)")
        plant = robot.plant.ToSymbolic()
        context = plant.CreateDefaultContext()
        self.massless_bodies = []
        vanishing = []
        for i in range(1, plant.num_bodies()):
            body = plant.get_body(BodyIndex(i))
            if robot.plant.get_body(BodyIndex(i)).default_mass() == 0.0:
                mu = Variable(f"mass_{body.name()}")
                body.SetMass(context, Expression(mu))
                vanishing.append(mu)
                self.massless_bodies.append(body.name())
        self.q = [Variable(name) for name in robot.position_names]
        angles = [v for v, (_, kind) in zip(self.q, robot.description.position_joints) if kind == "revolute"]
        try:
            self.basis = TrigBasis(angles, vanishing)
            self._derive(plant, context, robot)
        except ValueError as e:   # the series encoding's limits (12 angles, frequency 15)
            raise DescriptionError(robot.description.source, "joints", f"{e}; use the numeric model "
                                   "(drake_mm.load_robot(...).mass_matrix(q), ...)") from None
        self.seconds = time.perf_counter() - start

    def _derive(self, plant, context, robot):
        q = np.array([Expression(v) for v in self.q])
        plant.SetPositions(context, q)
        terms = PlantModel(plant, robot.handles, robot.description)
        memo = {}
        with np.errstate(invalid="ignore"):   # numpy flags object-array products spuriously
            read = np.vectorize(lambda e: TrigSeries.from_expression(self.basis, e, memo), otypes=[object])
            self.A = _pruned(read(terms.constraint.constraint_matrix(q)))
            self.S = _pruned(read(terms.constraint.configuration_kinematics(q)))
            J = read(terms.task_jacobian(context))
            self.D = _pruned(read(terms.mass_matrix(context)))
            self.g = _pruned(read(terms.gravity(context)).reshape(-1, 1))
        self.B = _pruned(_matmul(J, self.S))
        self.M = _pruned(_matmul(_matmul(self.S.T, self.D), self.S))

    @property
    def names(self) -> dict:
        """The symbols: q (positions), eta (actuator velocities), r (task)."""
        return {"q": self.robot.position_names, "eta": self.robot.velocity_names, "r": self.robot.task_names}

    def evaluate(self, name: str, q) -> np.ndarray:
        """The matrix `name` (A, S, B, D, M or g) at the configuration q, in numbers."""
        matrix = getattr(self, name)
        env = dict(zip(self.q, np.asarray(q, float)))
        angles = np.array([env[v] for v in self.basis.angles])
        atoms = evaluate_atoms(self.basis, env)
        return np.vectorize(lambda s: s.evaluate(angles, atoms), otypes=[float])(matrix)


def _matmul(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    out = np.empty((X.shape[0], Y.shape[1]), dtype=object)
    for i in range(X.shape[0]):
        for j in range(Y.shape[1]):
            acc = TrigSeries(X[0, 0].basis)
            for k in range(X.shape[1]):
                if len(X[i, k]) and len(Y[k, j]):
                    acc = acc + X[i, k] * Y[k, j]
            out[i, j] = acc
    return out


def _pruned(matrix: np.ndarray) -> np.ndarray:
    """Drops round-off: terms below 1e-13 of the matrix's largest coefficient."""
    scale = max((s.max_abs() for s in matrix.flat), default=0.0)
    return np.vectorize(lambda s: s.pruned(1e-13 * scale), otypes=[object])(matrix)


def dh_table_rows(robot: Robot) -> list[dict]:
    """The DH table in SI units: theta and d are the constant offsets (numbers, rad and m);
    `variable` says which of them the joint variable adds to."""
    return [{"i": i, "name": j.name, "type": j.type, "alpha": j.alpha, "a": j.a, "theta": j.theta, "d": j.d,
             "variable": "theta" if j.type == "revolute" else "d"}
            for i, j in enumerate(robot.description.joints, start=1)]


__all__ = ["ClosedFormModel", "MATRICES", "SYMMETRIC", "dh_table_rows"]
