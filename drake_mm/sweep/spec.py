"""The sweep file: what a sweep varies, as typed data (Drake's typed YAML, as scenarios).

A sweep file (YAML):

    scenario: paper_5dof                 # base scenario (bundled name or path, relative to this file)
    scenario_text: "{duration: 1.0}"     # optional, merged first
    seed: 7                              # random samples are drawn from (seed, sample)
    samples: 4                           # random samples per grid point (default 1)
    grid:                                # every combination
      controller.K0: [[4, 4, 4], [16, 16, 16]]
      model_mismatch.mass_scale[0]: [1.0, 2.0]
    random:                              # uniform: [low, high] or normal: [mean, std]
      initial_positions[3]: {uniform: [0.3, 0.6]}

The file passes the scenarios' guards (yaml_input: size, alias bombs, deep nesting;
YAML 1.2 numbers: 1e-6 is a number; here also no tags or keys given twice anywhere),
then `io/typed_yaml.load_typed` names the first field that does not fit `SweepSpec`
and loads it with Drake's `yaml_load_typed`, as scenarios and robot descriptions are.
A grid's values are scenario values: their type is the scenario field's at the
path, so they stay plain YAML here and are typed when a run's override is merged
into the base scenario (sweep_overrides), which is also where a bad value becomes
an "invalid" row rather than a refused sweep.
"""

import dataclasses
import json
import math
import typing
from pathlib import Path

import yaml

from drake_mm.io.errors import InputError, raising_as
from drake_mm.io.typed_yaml import check_structure, load_typed
from drake_mm.io.yaml_input import read_input_file, read_untyped

# Refused above this many runs unless --max-runs raises it: counted from the spec, before expansion.
DEFAULT_MAX_RUNS = 10_000
# Seeds and sample counts go to numpy's SeedSequence and into the table's int64 columns.
MAX_INTEGER = 2**63


class SweepError(InputError):
    """A malformed sweep file; names the file and field."""


@dataclasses.dataclass
class Distribution:
    """One random parameter: exactly one of the two, e.g. {uniform: [0.3, 0.9]}."""
    uniform: typing.Optional[typing.List[float]] = None   # [low, high]
    normal: typing.Optional[typing.List[float]] = None    # [mean, std]

    @property
    def kind(self) -> str:
        return "uniform" if self.uniform is not None else "normal"

    @property
    def args(self) -> list[float]:
        return self.uniform if self.uniform is not None else self.normal

    @property
    def middle(self) -> float:
        """The value a path is validated at before the sweep runs."""
        a, b = self.args
        return (a + b) / 2 if self.kind == "uniform" else a

    def as_yaml(self) -> dict:
        """{kind: [a, b]}, as written in the file (and hashed into the sweep's fingerprint)."""
        return {self.kind: list(self.args)}


NULL_AS_DEFAULT = ("scenario", "scenario_text", "grid", "random")


@dataclasses.dataclass
class SweepSpec:
    """A base scenario and what to vary over it."""
    scenario: str = ""            # bundled scenario name or path (relative to the sweep file)
    scenario_text: str = ""       # YAML merged over the base scenario first
    seed: int = 0                 # random draws come from (seed, sample)
    samples: int = 1              # random draws per grid point
    # path -> the values to take (scenario values, typed by the scenario's field at the path)
    grid: dict = dataclasses.field(default_factory=dict)
    random: typing.Dict[str, Distribution] = dataclasses.field(default_factory=dict)   # path -> distribution
    # Where the spec came from, for error messages (not a YAML field).
    source: str = dataclasses.field(default="<sweep>", metadata={"yaml": False})

    @property
    def parameters(self) -> list[str]:
        return list(self.grid) + [p for p in self.random if p not in self.grid]


def load_sweep(path_or_text, text: str | None = None) -> SweepSpec:
    """Reads a sweep file (or `text`, with path_or_text naming it in messages).

    Raises:
        SweepError: naming the file and the first field that is wrong, on one line.
    """
    with raising_as(SweepError):
        if text is None:
            path = Path(path_or_text)
            source, text, base_dir = str(path), read_input_file(path, "sweep .yaml"), path.parent
        else:
            source, base_dir = str(path_or_text), None
        spec = _typed(_plain_yaml(read_untyped(text, source), source), source)
        _check(spec)
    if base_dir is not None and ("/" in spec.scenario or spec.scenario.endswith((".yaml", ".yml"))) \
            and not Path(spec.scenario).is_absolute() and (base_dir / spec.scenario).is_file():
        spec.scenario = str(base_dir / spec.scenario)
    return spec


def _typed(data, source: str) -> SweepSpec:
    """The YAML data as a SweepSpec, through Drake's typed loader (the grid kept as it is)."""
    grid = {}
    if isinstance(data, dict):
        # A null one is as if left out: its default (a missing scenario is reported as such).
        data = {k: v for k, v in data.items() if v is not None or k not in NULL_AS_DEFAULT}
        if isinstance(data.get("scenario_text"), dict):
            data["scenario_text"] = json.dumps(data["scenario_text"])   # a mapping is YAML text too
        random = data.get("random", {})
        if not isinstance(random, dict):
            raise SweepError(source, "random", f"is {random!r}; expected a mapping path -> "
                             "{uniform|normal: [a, b]}")
        for path, dist in random.items():   # (check_structure leaves a mapping's values to us)
            check_structure(dist, Distribution, source, f"random.{path}")
        grid = data.pop("grid", {})
    # What Drake reads is what was checked: the guarded parse, written again (PyYAML writes
    # floats so that they read back as numbers), without the grid: scenario data, typed per run.
    spec = load_typed(SweepSpec, yaml.safe_dump(data), source, SweepError, "a sweep like diagrams/sweep_gains.yaml")
    spec.grid, spec.source = grid, source
    return spec


def _check(spec: SweepSpec) -> None:
    """What the types cannot say: ranges, one distribution per path, something varied."""
    source = spec.source
    if not spec.scenario:
        raise SweepError(source, "scenario", "missing; expected a bundled scenario name or a path")
    for key, low in (("seed", 0), ("samples", 1)):
        value = getattr(spec, key)
        if not low <= value < MAX_INTEGER:
            raise SweepError(source, key, f"is {value!r}; expected an integer >= {low} (and below 2**63)")
    if not isinstance(spec.grid, dict):
        raise SweepError(source, "grid", "expected a mapping path -> ...")
    for path, values in spec.grid.items():
        parse_path(path, source, f"grid.{path}")
        if not isinstance(values, list) or not values:
            raise SweepError(source, f"grid.{path}", "expected a non-empty list of values")
    for path, dist in spec.random.items():
        where = f"random.{path}"
        parse_path(path, source, where)
        if path in spec.grid:
            raise SweepError(source, where, "is also in grid; expected each path in one of them")
        if (dist.uniform is None) == (dist.normal is None):
            raise SweepError(source, where, f"is {_given(dist)}; expected {{uniform: [low, high]}} or "
                             "{normal: [mean, std]}")
        kind, args = dist.kind, dist.args
        if not (len(args) == 2 and all(math.isfinite(a) for a in args)):
            raise SweepError(source, f"{where}.{kind}", f"is {args!r}; expected two finite numbers")
        if (kind == "uniform" and not args[0] <= args[1]) or (kind == "normal" and not args[1] >= 0):
            raise SweepError(source, f"{where}.{kind}", f"is {args!r}; expected " +
                             ("[low, high] with low <= high" if kind == "uniform" else "[mean, std] with std >= 0"))
    if not spec.grid and not spec.random:
        raise SweepError(source, "", "varies nothing; expected a grid and/or random section")


def _given(dist: Distribution) -> str:
    given = {k: v for k, v in dataclasses.asdict(dist).items() if v is not None}
    return repr(given) if given else "{}"


def _plain_yaml(data, source, path=""):
    """Plain dicts, lists and scalars; a key given twice or a !tag anywhere is a SweepError.

    (io/typed_yaml does the same for the fields it types; the grid's values are plain YAML.)
    """
    where = path or "(top level)"
    if getattr(data, "yaml_tag", None):
        raise SweepError(source, where, f"has a tag !{data.yaml_tag}; expected plain YAML")
    for key, line in getattr(data, "duplicates", ()):
        raise SweepError(source, f"{path}.{key}" if path else str(key), f"is given twice (again on line {line}); "
                         "expected each field once")
    if isinstance(data, dict):
        return {k: _plain_yaml(v, source, f"{path}.{k}" if path else str(k)) for k, v in data.items()}
    if isinstance(data, list):
        return [_plain_yaml(v, source, f"{where}[{i}]") for i, v in enumerate(data)]
    if isinstance(data, str):
        return str(data)
    return data


def parse_path(path: str, source="<sweep>", field=None) -> list:
    """'initial_positions[3]' -> ['initial_positions', 3]; 'controller.K0' -> ['controller', 'K0']."""
    parts = []
    for piece in str(path).split("."):
        name, _, rest = piece.partition("[")
        if not name.isidentifier():
            raise SweepError(source, field or path, f"{piece!r} is not a field name; expected e.g. controller.K0 "
                             "or initial_positions[3]")
        parts.append(name)
        while rest:
            index, close, rest = rest.partition("]")
            if not close or not index.isdigit() or (rest and not rest.startswith("[")):
                raise SweepError(source, field or path, f"bad index in {piece!r}; expected name[i]")
            parts.append(int(index))
            rest = rest[1:]
    return parts


def count_runs(spec: SweepSpec) -> int:
    """The number of runs, from the spec alone (nothing expanded)."""
    return math.prod(len(v) for v in spec.grid.values()) * (spec.samples if spec.random else 1)


def check_size(spec: SweepSpec, max_runs: int = DEFAULT_MAX_RUNS) -> int:
    """Raises SweepError if the spec has more than `max_runs` runs; returns the count."""
    count = count_runs(spec)
    if count > max_runs:
        what = " x ".join([f"{len(v)} ({p})" for p, v in spec.grid.items()] +
                          ([f"{spec.samples} samples"] if spec.random else []))
        raise SweepError(spec.source, "grid" if spec.grid else "samples", f"gives {count:.4g} runs ({what}); "
                         f"expected at most {max_runs} (raise the limit with --max-runs if you mean it)")
    return count
