"""The models in closed form, as the paper obtains them (Section 5).

The same `PlantModel` code runs on the plant converted to Drake's symbolic scalar
type, so A(q), S(q), J(q), D(q) and g(q) come out as expressions in q; each entry is
then read into its canonical trigonometric form (`trig_series`), and B = J S and
M = SᵀDS are formed in that form. Printing is in `printing`.

Massless bodies (a URDF's root link, a tool frame's link) are fine numerically but
not symbolically: Drake sums the spatial inertias of each mobilized body starting
from zero mass and divides by the running total mass (`SpatialInertia::operator+=`,
called from `MultibodyTree::CalcFrameBodyPoses`); for double it replaces 0/0 by an
arithmetic mean, for symbolic scalars it cannot test for zero and throws "Division
by zero". So each massless body gets a symbolic mass μ in the symbolic context, and
the model is taken at μ = 0: D is linear in each body's mass, and the only terms
that divide by μ have an exact zero numerator (0/μ = 0).

Welded bodies are lumped first (`lumped_plant`): a stock robot file welds dozens of links
(TIAGo: 79 bodies on 11 joints) and each would add its own terms to every expression.

What a whole closed form costs is the size of its entries, not the number of bodies: the
PUMA's J has at most 23 terms per entry and its D 54 (0.4 s); TIAGo's J (8 angles, the arm's
URDF offsets are general rotations) has up to 21 394 and its D up to 252 554 (D[3,11] alone
44 s, the whole D more than 10 minutes). So D and M of a whole model are derived only while
J stays within `MAX_WHOLE_JACOBIAN_TERMS`; beyond it the model has A, S, B and g, says why D
and M are missing, and `entries` derives single entries of any matrix instead.
"""

import re
import time
from typing import Callable

import numpy as np
from pydrake.multibody.tree import BodyIndex
from pydrake.symbolic import Expression, Variable

from drake_mm.description.types import DescriptionError
from drake_mm.model.robot import Robot
from drake_mm.model.plant_model import PlantModel
from drake_mm.symbolic.lumped_plant import lump_welded_bodies
from drake_mm.symbolic.trig_series import TrigBasis, TrigSeries, evaluate_atoms

MATRICES = ("A", "S", "B", "D", "M", "g")
SYMMETRIC = ("D", "M")
# D's entries grow like products of J's: the PUMA's J has 23 terms at most (D 54, 0.4 s), a Panda
# on an omnidirectional base 3 506 (D 6 129, 242 s), TIAGo 21 394 (D 252 554, minutes per entry).
# Above this, a whole model leaves D and M out: its D would take a minute or more.
MAX_WHOLE_JACOBIAN_TERMS = 1000
QUIET_SECONDS = 5.0   # a derivation this short prints no progress (every bundled DH robot, even on a busy machine)
_ENTRY = re.compile(r"\s*([ASBDMg])\[\s*(\d+)\s*(?:,\s*(\d+)\s*)?\]\s*")


def parse_entries(text: str) -> list[tuple[str, int, int]]:
    """'D[1,1],g[3]' as [("D", 0, 0), ("g", 2, 0)] (1-based in the text, 0-based out).

    Raises:
        ValueError: text that is not a comma-separated list of NAME[i,j] (g[i]) entries.
    """
    out = []
    for part in re.findall(r"[^,\[\]]*\[[^\]]*\]|[^,]+", text):
        match = _ENTRY.fullmatch(part)
        if not match or (match.group(1) != "g" and match.group(3) is None) or int(match.group(2)) < 1 \
                or (match.group(3) is not None and int(match.group(3)) < 1):
            raise ValueError(f"{part.strip()!r} is not an entry; expected NAME[i,j] with NAME one of "
                             f"{', '.join(MATRICES)} (g[i] for g), 1-based, e.g. D[1,1],g[3]")
        out.append((match.group(1), int(match.group(2)) - 1, int(match.group(3) or 1) - 1))
    if not out:
        raise ValueError("is empty; expected entries such as D[1,1],g[3]")
    return out


class ClosedFormModel:
    """A(q), S(q), B(q) = J S, D(q), M(q) = SᵀDS and g(q) of a robot in closed form.

    Each attribute is an object array of `TrigSeries` (g a column); `evaluate(name, q)`
    gives the numbers, `seconds` how long the derivation took. With `entries`, only those
    entries (and A, S) are derived, the others are None; a whole model whose J is too large
    (`MAX_WHOLE_JACOBIAN_TERMS`) has D = M = None and `left_out` says why.

    Args:
        robot: the robot.
        entries: [(name, i, j)] (0-based; `parse_entries`) to derive alone, or None for all.
        progress: called with one line per stage (a matrix, or a block of its rows), e.g. to
            print on stderr during a long derivation.
    """

    def __init__(self, robot: Robot, entries: list[tuple[str, int, int]] | None = None,
                 progress: Callable[[str], None] | None = None):
        start = time.perf_counter()
        self.robot = robot
        self.entries = None if entries is None else list(dict.fromkeys(entries))
        n, p, m = robot.num_positions, len(robot.task_names), robot.num_actuators
        shapes = {"A": (n, robot.num_constraints), "S": (n, m), "B": (p, m), "D": (n, n), "M": (m, m), "g": (n, 1)}
        for name, i, j in self.entries or []:
            rows, cols = shapes[name]
            if i >= rows or j >= cols:
                raise DescriptionError(robot.description.source, "--entries", f"{name}[{i + 1},{j + 1}] is outside "
                                       f"{name}, which is {rows}x{cols}; expected 1-based indices within it")
        self.left_out = ""
        self._progress = progress or (lambda line: None)
        self._held = []
        self._start = start
        self.lumped = lump_welded_bodies(robot.plant, robot.handles)
        self._say(f"{robot.name}: {robot.num_positions} coordinates, {self.lumped.plant.num_bodies() - 1} bodies "
                  f"once welds are lumped ({self.lumped.bodies} in the plant)")
        plant = self.lumped.plant.ToSymbolic()
        context = plant.CreateDefaultContext()
        self.massless_bodies = []
        vanishing = []
        for i in range(1, plant.num_bodies()):
            body = plant.get_body(BodyIndex(i))
            if self.lumped.plant.get_body(BodyIndex(i)).default_mass() == 0.0:
                mu = Variable(f"mass_{body.name()}")
                body.SetMass(context, Expression(mu))
                vanishing.append(mu)
                self.massless_bodies.append(body.name())
        self.q = [Variable(name) for name in robot.position_names]
        angles = [v for v, (_, kind) in zip(self.q, robot.description.position_joints) if kind == "revolute"]
        try:
            self.basis = TrigBasis(angles, vanishing)
            self._derive(plant, context, robot, self.lumped.handles)
        except ValueError as e:   # the series encoding's limits (12 angles, frequency 15)
            raise DescriptionError(robot.description.source, "joints", f"{e}; use the numeric model "
                                   "(drake_mm.load_robot(...).mass_matrix(q), ...)") from None
        self.seconds = time.perf_counter() - start

    def _say(self, line: str) -> None:
        """Progress, once the derivation has run `QUIET_SECONDS`: the lines held till then first."""
        elapsed = time.perf_counter() - self._start
        self._held.append(f"{line} [{elapsed:.1f} s]")
        if elapsed >= QUIET_SECONDS:
            for held in self._held:
                self._progress(held)
            self._held = []

    def _derive(self, plant, context, robot, handles):
        q = np.array([Expression(v) for v in self.q])
        plant.SetPositions(context, q)
        plant_model = PlantModel(plant, handles, robot.description)
        memo = {}
        with np.errstate(invalid="ignore"):   # numpy flags object-array products spuriously
            self.A = _pruned(self._read("A", plant_model.constraint.constraint_matrix(q), memo))
            self.S = _pruned(self._read("S", plant_model.constraint.configuration_kinematics(q), memo))
            wanted = self._wanted(robot)   # needs S: which J and D entries B and M need
            J = self._read("J", plant_model.task_jacobian(context), memo, wanted.get("J"))
            self.g = _pruned(self._read("g", plant_model.gravity(context).reshape(-1, 1), memo, wanted.get("g")))
            largest = max((len(s) for s in J.flat if s is not None), default=0)
            if self.entries is None and largest > MAX_WHOLE_JACOBIAN_TERMS:
                self.left_out = (f"J has entries of up to {largest} terms (more than {MAX_WHOLE_JACOBIAN_TERMS}), "
                                 "and D's are sums of products of J's (minutes per entry, even a short one: Drake's "
                                 "expression of every entry spans the whole tree); --entries D[i,j],M[i,j] derives "
                                 "single entries")
                self._say(f"D and M not derived: {self.left_out}")
                self.D = None
            else:
                self.D = _pruned(self._read("D", plant_model.mass_matrix(context), memo, wanted.get("D"),
                                            symmetric=True))
        self.B = _pruned(_matmul(J, self.S, self._rows("B")))
        self.M = None if self.D is None else _pruned(_matmul(_matmul(self.S.T, self.D), self.S, self._rows("M")))
        self._say("done")

    def _rows(self, name):
        """The (i, j) of `name` to form, or None for all."""
        return None if self.entries is None else {(i, j) for n, i, j in self.entries if n == name}

    def _wanted(self, robot) -> dict:
        """{"J"|"g"|"D": set of (i, j) to read} for `entries`, or {} (read all); needs S."""
        if self.entries is None:
            return {}
        n = robot.num_positions
        want = {"J": set(), "g": set(), "D": set()}
        for name, i, j in self.entries:
            if name == "g":
                want["g"].add((i, 0))
            elif name == "D":
                want["D"].add((min(i, j), max(i, j)))
            elif name in ("B", "M"):   # B = J S, M = Sᵀ D S: the J and D entries that meet S's nonzeros
                ks = [k for k in range(n) if len(self.S[k, j])]
                if name == "B":
                    want["J"] |= {(i, k) for k in ks}
                else:
                    ls = [k for k in range(n) if len(self.S[k, i])]
                    want["D"] |= {(min(k, l), max(k, l)) for k in ls for l in ks}
        return want

    def _read(self, name, matrix, memo, only=None, symmetric=False) -> np.ndarray:
        """The matrix's entries as TrigSeries, all or the (i, j) in `only` (the others None),
        saying how far it got; `symmetric` reads the upper triangle and mirrors it."""
        matrix = np.asarray(matrix)
        out = np.full(matrix.shape, None, dtype=object)
        rows, cols = matrix.shape
        todo = [(i, j) for i in range(rows) for j in range(cols) if not (symmetric and j < i)
                and (only is None or (i, j) in only)]
        done, said = 0, time.perf_counter()
        for i, j in todo:
            out[i, j] = TrigSeries.from_expression(self.basis, matrix[i, j], memo)
            if symmetric:
                out[j, i] = out[i, j]
            done += 1
            if len(todo) > 1 and time.perf_counter() - said > 5.0 and done < len(todo):
                said = time.perf_counter()   # a line per ~5 s of work, not per entry
                self._say(f"{name}: {done}/{len(todo)} entries")
        if todo and name not in ("A", "S"):
            self._say(f"{name}: {len(todo)} entr{'y' if len(todo) == 1 else 'ies'} read")
        return out

    @property
    def names(self) -> dict:
        """The symbols: q (positions), eta (actuator velocities), r (task)."""
        return {"q": self.robot.position_names, "eta": self.robot.velocity_names, "r": self.robot.task_names}

    def evaluate(self, name: str, q) -> np.ndarray:
        """The matrix `name` (A, S, B, D, M or g) at the configuration q, in numbers (NaN where not derived)."""
        matrix = getattr(self, name)
        if matrix is None:
            raise ValueError(f"{name} is not derived: {self.left_out}")
        env = dict(zip(self.q, np.asarray(q, float)))
        angles = np.array([env[v] for v in self.basis.angles])
        atoms = evaluate_atoms(self.basis, env)
        return np.vectorize(lambda s: np.nan if s is None else s.evaluate(angles, atoms), otypes=[float])(matrix)


def _matmul(X: np.ndarray, Y: np.ndarray, only: set | None = None) -> np.ndarray:
    """X Y of TrigSeries matrices; with `only`, just those (i, j) (the rest None). A None
    factor (not derived) counts as 0 only where its partner is 0, else the product is None."""
    out = np.full((X.shape[0], Y.shape[1]), None, dtype=object)
    basis = next(s for s in list(X.flat) + list(Y.flat) if s is not None).basis
    for i in range(X.shape[0]):
        for j in range(Y.shape[1]):
            if only is not None and (i, j) not in only:
                continue
            acc = TrigSeries(basis)
            for k in range(X.shape[1]):
                x, y = X[i, k], Y[k, j]
                if (x is not None and not len(x)) or (y is not None and not len(y)):
                    continue
                if x is None or y is None:
                    acc = None
                    break
                acc = acc + x * y
            out[i, j] = acc
    return out


def _pruned(matrix: np.ndarray) -> np.ndarray:
    """Drops round-off: terms below 1e-13 of the matrix's largest coefficient."""
    scale = max((s.max_abs() for s in matrix.flat if s is not None), default=0.0)
    return np.vectorize(lambda s: None if s is None else s.pruned(1e-13 * scale), otypes=[object])(matrix)


def dh_table_rows(robot: Robot) -> list[dict]:
    """The DH table in SI units: theta and d are the constant offsets (numbers, rad and m);
    `variable` says which of them the joint variable adds to."""
    return [{"i": i, "name": j.name, "type": j.type, "alpha": j.alpha, "a": j.a, "theta": j.theta, "d": j.d,
             "variable": "theta" if j.type == "revolute" else "d"}
            for i, j in enumerate(robot.description.joints, start=1)]


__all__ = ["ClosedFormModel", "MATRICES", "MAX_WHOLE_JACOBIAN_TERMS", "SYMMETRIC", "dh_table_rows", "parse_entries"]
