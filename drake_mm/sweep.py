"""Sweeps and Monte Carlo: many scenarios from one, run locally or on Dask, one table.

A sweep file (YAML):

    scenario: paper_5dof                 # base scenario (bundled name or path, relative to this file)
    scenario_text: "{duration: 1.0}"     # optional, merged first
    seed: 7                              # random samples are drawn from (seed, sample)
    samples: 4                           # random samples per grid point (default 1)
    grid:                                # every combination
      controller.K0: [[4, 4, 4], [16, 16, 16]]
      model_mismatch.mass_scale[0]: [1.0, 2.0]
    random:                              # uniform: [low, high] or normal: [mean, std]
      initial_positions[3]: {uniform: [0.0, 0.6]}

Paths are dotted scenario fields with optional [i] indices; a scalar for a list
field (model_mismatch.mass_scale: 1.5, controller.K0: [4, 16]) means that one
value for every entry. The file is read as scenarios are (YAML 1.2: 1e-6 is a
number). Before anything runs, the base scenario and one override of each path
are validated (a typo in a path, an index out of range: exit 2), and the number
of runs is counted from the spec and refused above `--max-runs` (default
10000); runs are then generated one at a time, never all in memory. Each run's
override is YAML merged over the base with load_scenario's validation, so an
invalid sampled value is a row with status "invalid".

Rows are appended to <out>/results.csv as runs finish and keyed by run_id, a
hash of the run's content: the base scenario's and robot's file contents, the
scenario text, the varied values, seed and sample. A rerun skips the rows
already there and retries interrupted ones; a sweep whose spec or base files
changed since is refused in that --out (sweep.json holds the fingerprint).
At the end the table is also written as results.npz (typed columns: integers,
floats with NaN for a missing number, booleans, text; a missing count is -1)
and results.parquet (nulls for missing values) if pyarrow is installed, and plotted.
"""

import copy
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import multiprocessing
import re
import signal
import sys
import time
import typing
import warnings
from pathlib import Path

import numpy as np

from drake_mm import atomic_io, interrupts
from drake_mm.errors import InputError
from drake_mm.schema_check import read_input_file, read_untyped

SUMMARY_COLUMNS = ("final_task_error_norm", "peak_task_error_norm", "max_constraint_residual",
                   "saturation_time_s", "failure_time_s", "sim_time_s", "wall_time_s", "steps",
                   "derivative_evaluations", "model_mismatch", "model_mismatch_fields",
                   # formulation contact (empty otherwise): the wheels' measured slip
                   "max_lateral_slip_speed", "max_longitudinal_slip_speed", "slip_distance")
ID_COLUMNS = ("run_id", "index", "sample", "seed")
STATUS_COLUMNS = ("status", "reason", "run_wall_s")
DISTRIBUTIONS = ("uniform", "normal")
TEXT_COLUMNS = ("run_id", "status", "reason", "model_mismatch_fields")
INT_COLUMNS = ("index", "sample", "seed", "steps", "derivative_evaluations")
BOOL_COLUMNS = ("model_mismatch",)
MISSING_INT = -1   # a count that a run does not have (an invalid row's steps) in results.npz
# Refused above this many runs unless --max-runs raises it: counted from the spec, before expansion.
DEFAULT_MAX_RUNS = 10_000
DASK_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")
DASK_CONNECT_TIMEOUT_S = 5


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM stopped the sweep; the rows so far are kept and a rerun resumes."""


class SweepError(InputError):
    """A malformed sweep file; names the file and field."""


@dataclasses.dataclass
class SweepSpec:
    scenario: str
    scenario_text: str = ""
    seed: int = 0
    samples: int = 1
    grid: dict = dataclasses.field(default_factory=dict)     # path -> list of values
    random: dict = dataclasses.field(default_factory=dict)   # path -> {uniform|normal: [a, b]}
    source: str = "<sweep>"

    @property
    def parameters(self) -> list[str]:
        return list(self.grid) + [p for p in self.random if p not in self.grid]


@dataclasses.dataclass
class RunSpec:
    """One run, complete: it gives the same row wherever it executes."""
    run_id: str
    index: int
    sample: int
    seed: int
    values: dict          # path -> value (plain Python)
    scenario: str
    scenario_text: str


# ---------------------------------------------------------------- the sweep file

def load_sweep(path_or_text, text: str | None = None) -> SweepSpec:
    """Reads a sweep file (or `text` with path_or_text naming it)."""
    try:
        if text is None:
            path = Path(path_or_text)
            source, text, base_dir = str(path), read_input_file(path, "sweep .yaml"), path.parent
        else:
            source, base_dir = str(path_or_text), None
        # The scenarios' reader: YAML 1.2 numbers (1e-6), alias bombs and deep nesting refused.
        data = read_untyped(text, source)
    except InputError as e:
        raise SweepError(e.source, e.field, e.problem) from None
    data = _plain_yaml(data, source)
    if not isinstance(data, dict):
        raise SweepError(source, "", "expected a mapping with scenario, grid and/or random")
    known = {"scenario", "scenario_text", "seed", "samples", "grid", "random"}
    for key in data:
        if key not in known:
            raise SweepError(source, str(key), f"unknown field; expected one of {sorted(known)}")
    if not isinstance(data.get("scenario"), str):
        raise SweepError(source, "scenario", "missing; expected a bundled scenario name or a path")
    scenario = data["scenario"]
    if base_dir is not None and ("/" in scenario or scenario.endswith((".yaml", ".yml"))) \
            and not Path(scenario).is_absolute() and (base_dir / scenario).is_file():
        scenario = str(base_dir / scenario)
    scenario_text = data.get("scenario_text") or ""
    if not isinstance(scenario_text, (str, dict)):
        raise SweepError(source, "scenario_text", "expected YAML text (or a mapping)")
    if isinstance(scenario_text, dict):
        scenario_text = json.dumps(scenario_text)
    for key in ("seed", "samples"):
        value = data.get(key, 0 if key == "seed" else 1)
        if isinstance(value, bool) or not isinstance(value, int) or not (0 if key == "seed" else 1) <= value < 2**63:
            raise SweepError(source, key, f"is {value!r}; expected an integer >= {0 if key == 'seed' else 1} "
                             "(and below 2**63)")
    grid = data.get("grid") or {}
    random = data.get("random") or {}
    if not isinstance(grid, dict) or not isinstance(random, dict):
        raise SweepError(source, "grid" if not isinstance(grid, dict) else "random", "expected a mapping path -> ...")
    for path, values in grid.items():
        _parse_path(path, source, f"grid.{path}")
        if not isinstance(values, list) or not values:
            raise SweepError(source, f"grid.{path}", "expected a non-empty list of values")
    for path, dist in random.items():
        _parse_path(path, source, f"random.{path}")
        if path in grid:
            raise SweepError(source, f"random.{path}", "is also in grid; expected each path in one of them")
        if not (isinstance(dist, dict) and len(dist) == 1 and next(iter(dist)) in DISTRIBUTIONS):
            raise SweepError(source, f"random.{path}", f"is {dist!r}; expected {{uniform: [low, high]}} or "
                             "{normal: [mean, std]}")
        (kind, args), = dist.items()
        if not (isinstance(args, list) and len(args) == 2 and all(_is_number(a) for a in args)):
            raise SweepError(source, f"random.{path}.{kind}", f"is {args!r}; expected two numbers")
        if (kind == "uniform" and not args[0] <= args[1]) or (kind == "normal" and not args[1] >= 0):
            raise SweepError(source, f"random.{path}.{kind}", f"is {args!r}; expected " +
                             ("[low, high] with low <= high" if kind == "uniform" else "[mean, std] with std >= 0"))
    if not grid and not random:
        raise SweepError(source, "", "varies nothing; expected a grid and/or random section")
    return SweepSpec(scenario=scenario, scenario_text=scenario_text, seed=int(data.get("seed", 0)),
                     samples=int(data.get("samples", 1)), grid=grid, random=random, source=source)


def _plain_yaml(data, source, path=""):
    """Plain dicts, lists and scalars; a key given twice or a !tag is a SweepError."""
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


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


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


def _parse_path(path: str, source="<sweep>", field=None) -> list:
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


# ---------------------------------------------------------------- runs and overrides

def iter_runs(spec: SweepSpec, fingerprint: str | None = None):
    """Every run, one at a time: grid combinations x samples, random values drawn from (seed, sample).

    Args:
        fingerprint: base_fingerprint(spec), the content the run ids are keyed on (computed if None).
    """
    fingerprint = base_fingerprint(spec) if fingerprint is None else fingerprint
    grid_paths = list(spec.grid)
    samples = spec.samples if spec.random else 1
    combos = itertools.product(*(spec.grid[p] for p in grid_paths))
    for index, (combo, s) in enumerate(((c, s) for c in combos for s in range(samples))):
        values = {**dict(zip(grid_paths, combo)), **_draw(spec, s)}
        key = json.dumps({"base": fingerprint, "values": values, "seed": spec.seed, "sample": s}, sort_keys=True)
        yield RunSpec(run_id=hashlib.sha256(key.encode()).hexdigest()[:16], index=index, sample=s,
                      seed=spec.seed, values=values, scenario=spec.scenario, scenario_text=spec.scenario_text)


def _draw(spec: SweepSpec, sample: int) -> dict:
    rng = np.random.default_rng([spec.seed, sample])   # the same draws at every grid point
    row = {}
    for path, dist in spec.random.items():
        (kind, (a, b)), = dist.items()
        row[path] = float(rng.uniform(a, b) if kind == "uniform" else rng.normal(a, b))
    return row


def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run as a list (for small sweeps and tests; run_sweep streams iter_runs)."""
    return list(iter_runs(spec))


def _file_digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def base_fingerprint(spec: SweepSpec) -> str:
    """A hash of everything besides the varied values that decides a row: the base scenario
    file, the scenario text, the robot description(s) and an arm file, by content."""
    from drake_mm.description_cache import cached_description
    from drake_mm.scenario import resolve_scenario_path
    base = _base_scenario(spec.scenario, spec.scenario_text)
    parts = {"scenario_file": _file_digest(resolve_scenario_path(spec.scenario)), "text": spec.scenario_text}
    for key, robot in (("robot", base.robot), ("mismatch_robot", base.model_mismatch.robot)):
        if robot is not None:
            from drake_mm.description import resolve_robot_path
            parts[key] = _file_digest(resolve_robot_path(robot))
            arm = cached_description(robot).arm_model
            if arm is not None and arm.path:
                parts[f"{key}_arm"] = _file_digest(arm.path)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def spec_fingerprint(spec: SweepSpec, base: str | None = None) -> str:
    """The whole sweep's identity: its base content and what it varies, how and how often."""
    data = {"base": base_fingerprint(spec) if base is None else base, "grid": spec.grid, "random": spec.random,
            "seed": spec.seed, "samples": spec.samples}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def validate_spec(spec: SweepSpec) -> None:
    """The base scenario, and one override of each path, validated before any run.

    A grid path passes if any of its values gives a valid scenario (a sweep may probe
    invalid values on purpose: those become "invalid" rows); a random path is tried at
    the middle of its distribution.

    Raises:
        SweepError naming the sweep file and the field (exit 2).
    """
    try:
        base = _base_scenario(spec.scenario, spec.scenario_text)
    except InputError as e:
        raise SweepError(spec.source, "scenario", f"{spec.scenario!r} is not a valid scenario ({e})") from None
    tries = {f"grid.{p}": (p, v) for p, v in spec.grid.items()}
    for path, dist in spec.random.items():
        (kind, (a, b)), = dist.items()
        tries[f"random.{path}"] = (path, [(a + b) / 2 if kind == "uniform" else a])
    for field, (path, values) in tries.items():
        first = None
        for value in values:
            run = RunSpec("check", 0, 0, spec.seed, {path: value}, spec.scenario, spec.scenario_text)
            try:
                scenario_for(run, base)
                break
            except SweepError as e:   # the path itself is wrong: no value can fix it
                raise SweepError(spec.source, field, e.problem) from None
            except InputError as e:
                first = first or e
        else:
            raise SweepError(spec.source, field, f"no value gives a valid scenario; the first: {first.field}: "
                             f"{first.problem}")


def _field_type(parts):
    """The annotated type at a path of Scenario fields (None when not a dataclass field)."""
    from drake_mm.scenario import Scenario
    cls = Scenario
    tp = None
    for part in parts:
        if isinstance(part, int):
            return None
        if not dataclasses.is_dataclass(cls):
            return None
        hints = typing.get_type_hints(cls)
        if part not in hints:
            return None
        tp = hints[part]
        inner = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
        cls = inner[0] if typing.get_origin(tp) is typing.Union else tp
    return tp


def _is_list_type(tp) -> bool:
    if tp is None:
        return False
    if typing.get_origin(tp) is typing.Union:
        return any(_is_list_type(a) for a in typing.get_args(tp))
    return typing.get_origin(tp) is list


def _default_list(base, parts):
    """The list an index path changes when the base has none (zeros, unit scales, no offsets)."""
    from drake_mm.description import BASE_CONSTRAINTS
    from drake_mm.description_cache import cached_description
    d = cached_description(base.robot)
    n = d.num_positions
    m = n - BASE_CONSTRAINTS[d.base.kind]   # n − k actuators: k = 1 differential drive, 2 car-like, 0 omni
    head = ".".join(str(p) for p in parts)
    defaults = {"initial_positions": [0.0] * n, "initial_velocities": [0.0] * m,
                "model_mismatch.mass_scale": [1.0] * len(d.links),
                "model_mismatch.inertia_scale": [1.0] * len(d.links),
                "model_mismatch.length_scale": [1.0] * n,
                "model_mismatch.center_of_mass_offset": [[0.0, 0.0, 0.0] for _ in d.links]}
    return copy.deepcopy(defaults.get(head))


def _get(obj, parts):
    for part in parts:
        obj = obj[part] if isinstance(part, int) else getattr(obj, part)
    return obj


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return value


def build_override(base, values: dict) -> dict:
    """The nested override mapping for `values` (path -> value) over the loaded base scenario."""
    override = {}
    lists = {}   # the (top) list path -> the list being edited, for index paths
    for path, value in values.items():
        parts = _parse_path(path)
        value = _plain(value)
        first_index = next((i for i, p in enumerate(parts) if isinstance(p, int)), None)
        if first_index is None:
            if _is_list_type(_field_type(parts)) and not isinstance(value, list):
                value = _broadcast(base, parts, value)
            _set(override, parts, value)
            continue
        head = tuple(parts[:first_index])
        if head not in lists:
            try:
                current = _get(base, head)
            except (AttributeError, IndexError, KeyError, TypeError):
                raise SweepError("<sweep>", path, "does not name a scenario list") from None
            current = copy.deepcopy(_plain(current)) if current is not None else _default_list(base, head)
            if not isinstance(current, list):
                raise SweepError("<sweep>", path, f"indexes {'.'.join(map(str, head))}, which is not a list "
                                 "in the base scenario; expected the whole value instead")
            if head[-1] in ("mass_scale", "inertia_scale", "length_scale") and len(current) == 1:
                current = current * len(_default_list(base, head))   # a broadcast value, spelled out
            lists[head] = current
        target = lists[head]
        rest = parts[first_index:]
        try:
            for p in rest[:-1]:
                target = target[p]
            target[rest[-1]] = value
        except (IndexError, TypeError):
            raise SweepError("<sweep>", path, "index out of range for the base scenario's list") from None
    for head, lst in lists.items():
        _set(override, list(head), lst)
    return override


def _broadcast(base, parts, value) -> list:
    """A scalar for a list field: that value for every entry of the base's list (controller.K0: 4
    is [4, 4, 4]); the mismatch scales take a single value as one for all, [value]."""
    if parts[0] == "model_mismatch":
        return [value]
    try:
        current = _get(base, parts)
    except (AttributeError, IndexError, KeyError, TypeError):
        current = None
    if isinstance(current, list) and current and not isinstance(current[0], list):
        return [value] * len(current)
    default = _default_list(base, tuple(parts))
    return [value] * len(default) if default else [value]


def _set(tree: dict, parts, value):
    for p in parts[:-1]:
        tree = tree.setdefault(p, {})
    tree[parts[-1]] = value


# ---------------------------------------------------------------- executing one run (in any process)

_BASES: dict = {}   # per worker: (scenario, scenario_text) -> the loaded base Scenario


def _base_scenario(name, text):
    from drake_mm.scenario import load_scenario, resolve_scenario_path
    try:   # keyed by content: an edited base file is loaded again
        key = (name, text, _file_digest(resolve_scenario_path(name)))
    except (InputError, OSError):
        key = (name, text, None)   # load_scenario reports it
    if key not in _BASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _BASES[key] = load_scenario(name, text)
    return _BASES[key]


def scenario_for(run: RunSpec, base=None):
    """The validated Scenario of one run (raises ScenarioError/SweepError)."""
    from drake_mm.scenario import merge_scenario_text
    base = _base_scenario(run.scenario, run.scenario_text) if base is None else base
    text = json.dumps(build_override(base, run.values))
    return merge_scenario_text(base, text, f"sweep run {run.run_id} {json.dumps(run.values)}")


def run_one(run: RunSpec) -> dict:
    """One row: ids, varied values, status, reason and the summary's numbers. Never raises."""
    from drake_mm.run import run_scenario
    start = time.perf_counter()
    row = {"run_id": run.run_id, "index": run.index, "sample": run.sample, "seed": run.seed}
    row.update({p: json.dumps(v) if isinstance(v, list) else v for p, v in run.values.items()})
    try:
        scenario = scenario_for(run)
    except InputError as e:
        row.update(status="invalid", reason=str(e))
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                summary = run_scenario(scenario).summary
            row.update(status=summary["status"], reason=summary["reason"])
            row.update({k: summary.get(k) for k in SUMMARY_COLUMNS})
        except Exception as e:   # a build that raised: the sweep goes on
            row.update(status="failed", reason=f"{type(e).__name__}: {' '.join(str(e).split())}")
    row["run_wall_s"] = time.perf_counter() - start
    return row


def _worker_init():
    """Once per worker: import Drake and drake_mm (robot descriptions are then cached per process)."""
    import drake_mm.run  # noqa: F401
    warnings.simplefilter("ignore")


def _pool_worker_init():
    """A local pool worker leaves Ctrl-C to the main process, which ends it (a terminal's Ctrl-C
    reaches the whole process group; a worker must not turn its run into an "interrupted" row)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_init()


# ---------------------------------------------------------------- the table

def columns_for(spec: SweepSpec) -> list[str]:
    return list(ID_COLUMNS) + spec.parameters + list(STATUS_COLUMNS) + list(SUMMARY_COLUMNS)


def read_rows(csv_path: Path) -> list[dict]:
    """The rows already written (a torn last line from an interruption is dropped)."""
    if not csv_path.is_file():
        return []
    with open(csv_path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return []
        return [dict(zip(header, r)) for r in reader if len(r) == len(header) and r[0]]


class _Table:
    """results.csv, appended (and flushed) one row at a time.

    Rows of interrupted runs are dropped when the table is opened, so that a rerun
    retries them; so is a torn last line.
    """

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = path, columns
        existing = [r for r in read_rows(path) if r.get("status") != "interrupted"]
        if path.is_file():
            with open(path, newline="") as f:
                header = next(csv.reader(f), None)
            if header and header != columns:
                raise SweepError(str(path), "", f"has columns {header}; expected {columns} (another sweep's "
                                 "table? use another --out)")
        # Rewritten (atomically) without a torn last line, so appends start on a fresh line.
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_io.atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            w.writerows(existing)
        self.done = {r["run_id"] for r in existing}
        self._file = open(path, "a", newline="")
        self._writer = csv.DictWriter(self._file, columns, extrasaction="ignore")

    def append(self, row: dict):
        self._writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in self.columns})
        self._file.flush()
        self.done.add(row["run_id"])

    def close(self):
        self._file.close()


def _typed(value: str):
    if value == "":
        return None
    for cast in (int, float):
        try:
            return cast(value)
        except ValueError:
            pass
    if value in ("True", "False"):
        return value == "True"
    return value


def _column_kind(name: str, values: list) -> str:
    """'int', 'float', 'bool' or 'text' for a column of parsed CSV values (None: missing)."""
    if name in TEXT_COLUMNS:
        return "text"
    if name in INT_COLUMNS:
        return "int"
    if name in BOOL_COLUMNS:
        return "bool"
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float"
    if not present and name in SUMMARY_COLUMNS + STATUS_COLUMNS:
        return "float"   # e.g. failure_time_s when every run finished: a number column, all NaN
    return "text"


def _typed_rows(out_dir, run_ids=None) -> tuple[list[str], dict, dict]:
    """(names, {name: parsed values}, {name: kind}), sorted by run index; only `run_ids` if given."""
    rows = read_rows(Path(out_dir) / "results.csv")
    if run_ids is not None:
        rows = [r for r in rows if r["run_id"] in run_ids]
    rows.sort(key=lambda r: int(r["index"]))
    if not rows:
        return [], {}, {}
    names = list(rows[0])
    values, kinds = {}, {}
    for name in names:
        if name in TEXT_COLUMNS:
            values[name] = [r[name] for r in rows]
        else:
            values[name] = [_typed(r[name]) for r in rows]
        kinds[name] = _column_kind(name, values[name])
        if kinds[name] == "text" and name not in TEXT_COLUMNS:
            values[name] = ["" if v is None else r[name] for v, r in zip(values[name], rows)]
    return names, values, kinds


def load_table(out_dir, run_ids=None) -> dict:
    """The sweep's table as typed columns (numpy arrays), sorted by run index.

    Integers (index, sample, seed, steps, derivative_evaluations) are int64 with -1 for a
    missing count, model_mismatch is bool, numbers are float64 with NaN when missing, and
    the rest (run_id, status, reason, list-valued parameters as JSON) is text.
    """
    names, values, kinds = _typed_rows(out_dir, run_ids)
    columns = {}
    for name in names:
        v, kind = values[name], kinds[name]
        if kind == "int":
            columns[name] = np.array([MISSING_INT if x is None else int(x) for x in v], np.int64)
        elif kind == "bool":
            columns[name] = np.array([bool(x) for x in v], bool)
        elif kind == "float":
            columns[name] = np.array([math.nan if x is None else float(x) for x in v], np.float64)
        else:
            columns[name] = np.array(v, dtype=str)
    return columns


def write_columnar(out_dir, run_ids=None) -> list[Path]:
    """results.npz (always) and results.parquet (when pyarrow is installed), written atomically."""
    out_dir = Path(out_dir)
    table = load_table(out_dir, run_ids)
    written = [out_dir / "results.npz"]
    with atomic_io.atomic_path(written[0]) as tmp, open(tmp, "wb") as f:
        np.savez(f, **table)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:   # the `dask` extra brings pyarrow; without it the .npz is the columnar table
        return written
    names, values, kinds = _typed_rows(out_dir, run_ids)
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "text": pa.string()}
    arrays = {}
    for name in names:   # parquet has nulls: a missing value is null, not a sentinel
        v = values[name]
        if kinds[name] == "float":
            v = [None if x is None else float(x) for x in v]
        arrays[name] = pa.array(v, type=types[kinds[name]])
    with atomic_io.atomic_path(out_dir / "results.parquet") as tmp:
        pq.write_table(pa.table(arrays), str(tmp))
    return written + [out_dir / "results.parquet"]


def plot_table(out_dir, spec: SweepSpec) -> list[Path]:
    """error_vs_<param>.png for each parameter, and heatmap.png for a 2-D grid (sweep_plots.py)."""
    from drake_mm.sweep_plots import plot_sweep
    return plot_sweep(out_dir, spec, load_table(out_dir))


# ---------------------------------------------------------------- executors

class _Progress:
    def __init__(self, total: int, skipped: int, stream=sys.stderr, quiet=False):
        self.total, self.skipped, self.stream, self.quiet = total, skipped, stream, quiet
        self.done = self.failed = 0
        self.start = time.perf_counter()

    def update(self, row):
        self.done += 1
        self.failed += row["status"] != "ok"
        if not self.quiet:
            rate = self.done / max(time.perf_counter() - self.start, 1e-9)
            print(f"\rsweep: {self.done + self.skipped}/{self.total} done ({self.skipped} resumed), "
                  f"{self.failed} failed, {rate:.2f} runs/s", end="", file=self.stream, flush=True)

    def finish(self):
        if not self.quiet and self.done:
            print(file=self.stream, flush=True)


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def check_dask_address(address: str) -> str:
    """'tcp://host:port' (or tls://, ucx://, inproc://, ws://, wss://) or 'host:port'; else SweepError."""
    scheme, sep, rest = address.partition("://")
    if sep:
        if scheme not in DASK_SCHEMES or not rest:
            raise SweepError("--dask", address, f"unknown scheme {scheme!r}; expected e.g. tcp://127.0.0.1:8786 "
                             f"(schemes {list(DASK_SCHEMES)})")
    elif not re.fullmatch(r"[\w.\-\[\]:]+:\d+", address):
        raise SweepError("--dask", address, "is not a scheduler address; expected e.g. tcp://127.0.0.1:8786")
    return address


def _connect_dask(address: str):
    from distributed import Client
    check_dask_address(address)
    try:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError) as e:
        raise SweepError("--dask", address, f"cannot reach a Dask scheduler there within "
                         f"{DASK_CONNECT_TIMEOUT_S} s ({' '.join(str(e).split())[:200]}); expected a running "
                         "scheduler (dask scheduler) at that address") from None


def _end_pool(pool) -> None:
    """Ends a ProcessPoolExecutor now: pending runs cancelled, running workers terminated."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()


def _execute(runs, workers: int, dask_address, on_row, client=None):
    """Runs `runs` (an iterator), at most 2 per worker in flight, calling on_row as each ends.

    Ctrl-C / SIGTERM (KeyboardInterrupt here) stops at once: queued runs are cancelled and
    running ones ended (the local workers terminated), then it propagates.
    """
    runs = iter(runs)
    if client is not None or dask_address:
        from distributed import as_completed
        own = client is None
        client = _connect_dask(dask_address) if own else client
        futures = []
        try:
            client.run(_worker_init)   # imports once per worker, before any run is timed
            window = 2 * max(1, len(client.scheduler_info().get("workers", {})))

            def submit(run):
                return client.submit(run_one, run, pure=False, key=f"drake_mm-run-{run.run_id}")
            futures = [submit(r) for r in itertools.islice(runs, window)]
            pending = as_completed(futures)
            for future in pending:
                on_row(future.result())
                nxt = next(runs, None)
                if nxt is not None:
                    futures.append(submit(nxt))
                    pending.add(futures[-1])
        except BaseException:
            client.cancel([f for f in futures if not f.done()])
            raise
        finally:
            if own:
                client.close()
    elif workers > 1:
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=_pool_worker_init)
        try:
            inflight = {pool.submit(run_one, r) for r in itertools.islice(runs, 2 * workers)}
            while inflight:
                done, inflight = wait(inflight, timeout=0.5, return_when=FIRST_COMPLETED)
                for future in done:
                    on_row(future.result())
                    nxt = next(runs, None)
                    if nxt is not None:
                        inflight.add(pool.submit(run_one, nxt))
        except BaseException:
            _end_pool(pool)
            raise
        pool.shutdown(wait=True)
    else:
        for r in runs:
            on_row(run_one(r))


def run_sweep(spec: SweepSpec, out_dir, workers: int = 1, dask_address: str | None = None, client=None,
              plots: bool = True, quiet: bool = False, stream=sys.stderr, limit: int | None = None,
              finish_times: list | None = None, max_runs: int = DEFAULT_MAX_RUNS) -> dict:
    """Runs every run not yet in <out_dir>/results.csv; returns the table (columns).

    The spec is counted (at most `max_runs`) and validated first; the output directory is
    locked; runs are streamed. Interrupted (KeyboardInterrupt, or the CLI's SIGTERM), it
    keeps the rows so far, writes the columnar table and raises SweepInterrupted.

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn); 1 runs in this process.
        dask_address / client: run on an existing Dask distributed scheduler instead.
        limit: run at most this many of the missing runs (for tests of resuming).
        finish_times: if given, receives time.perf_counter() as each run completes (for `bench`).

    Raises:
        SweepError: a spec that is too large or invalid, a changed spec in the same out_dir.
        SweepInterrupted: stopped by Ctrl-C or SIGTERM.
    """
    total = check_size(spec, max_runs)
    if dask_address:
        check_dask_address(dask_address)
    validate_spec(spec)
    own_client = _connect_dask(dask_address) if dask_address and client is None else None
    try:
        return _run_sweep_in(spec, out_dir, workers, own_client or client, plots, quiet, stream, limit,
                             finish_times, total)
    finally:
        if own_client is not None:
            own_client.close()


def _run_sweep_in(spec, out_dir, workers, client, plots, quiet, stream, limit, finish_times, total) -> dict:
    with atomic_io.OutputDir(out_dir) as out:
        out_dir = out.path
        base = base_fingerprint(spec)
        _check_same_sweep(spec, out_dir, spec_fingerprint(spec, base))
        table = _Table(out_dir / "results.csv", columns_for(spec))
        skipped = len(table.done)
        progress = _Progress(total, skipped, stream, quiet)
        todo = (r for r in iter_runs(spec, base) if r.run_id not in table.done)
        if limit is not None:
            todo = itertools.islice(todo, limit)
        stopped = []

        def on_row(row):
            if row["status"] == "interrupted":   # in-process: this run was cut short; it is retried on resume
                stopped.append(row)
                raise KeyboardInterrupt
            table.append(row)
            progress.update(row)
            if finish_times is not None:
                finish_times.append(time.perf_counter())
            if interrupts.requested():   # a signal that arrived while a run was being summarized
                raise KeyboardInterrupt
        try:
            _execute(todo, workers, None, on_row, client)
        except KeyboardInterrupt:
            stopped.append(None)
        finally:
            with interrupts.shielded():
                table.close()
                progress.finish()
        with interrupts.shielded():
            ids = {r.run_id for r in iter_runs(spec, base)}   # this sweep's rows only
            write_columnar(out_dir, ids)
            if plots and not stopped:
                plot_table(out_dir, spec)
            result = load_table(out_dir, ids)
        if stopped:
            raise SweepInterrupted(f"{interrupts.reason()} after {progress.done + skipped} of {total} runs")
        return result


def _check_same_sweep(spec: SweepSpec, out_dir: Path, fingerprint: str) -> None:
    """Refuses a sweep whose rows would mix with another's; records this one's fingerprint."""
    record = out_dir / "sweep.json"
    has_rows = bool(read_rows(out_dir / "results.csv"))
    if has_rows:
        try:
            previous = json.loads(record.read_text()).get("fingerprint")
        except (OSError, ValueError, AttributeError):
            previous = None
        if previous != fingerprint:
            raise SweepError(str(out_dir / "results.csv"), "", "holds rows of another sweep (the spec, its base "
                             "scenario or robot file changed since, or sweep.json is missing); expected the same "
                             "sweep to resume: use another --out, or remove results.csv to start over")
    atomic_io.write_text(record, json.dumps({**dataclasses.asdict(spec), "fingerprint": fingerprint}, indent=2))


# ---------------------------------------------------------------- throughput

def bench(spec: SweepSpec, out_root, runs: int | None = None, stream=sys.stderr) -> dict:
    """Runs per second for 1 worker (in process), a 2-worker local pool and a 2-worker Dask LocalCluster.

    Each executor gets a fresh table and the same runs; start-up (pool, cluster) is counted.
    """
    out_root = Path(out_root)
    spec = copy.deepcopy(spec)
    result = {}
    cases = [("1 worker (in process)", dict(workers=1)), ("2 local workers", dict(workers=2)),
             ("dask LocalCluster, 2 workers", "dask")]
    for name, how in cases:
        out = out_root / f"bench_{len(result)}"
        if (out / "results.csv").exists():
            (out / "results.csv").unlink()
        start = time.perf_counter()
        finished = []
        if how == "dask":
            from distributed import Client, LocalCluster
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                              host="127.0.0.1") as cluster, Client(cluster) as client:
                table = run_sweep(spec, out, client=client, plots=False, quiet=True, limit=runs,
                                  finish_times=finished)
        else:
            table = run_sweep(spec, out, plots=False, quiet=True, limit=runs, finish_times=finished, **how)
        elapsed = time.perf_counter() - start
        n = len(table.get("run_id", []))
        # Steady state: from the first completed run to the last, so pool/cluster start-up and
        # per-worker imports (done once) do not count against the rate.
        steady = (len(finished) - 1) / (finished[-1] - finished[0]) if len(finished) > 2 else float("nan")
        result[name] = {"runs": n, "seconds": round(elapsed, 2), "runs_per_s": round(n / elapsed, 3),
                        "steady_runs_per_s": round(steady, 3)}
        print(f"bench: {name}: {n} runs in {elapsed:.2f} s = {n / elapsed:.2f} runs/s "
              f"(steady state {steady:.2f} runs/s)", file=stream, flush=True)
    one = result[cases[0][0]]["steady_runs_per_s"]
    result["scaling_vs_1_worker"] = {name: round(result[name]["steady_runs_per_s"] / one, 3) for name, _ in cases[1:]}
    print(f"bench: steady-state scaling vs 1 worker: {result['scaling_vs_1_worker']}", file=stream, flush=True)
    (out_root / "sweep_bench.json").write_text(json.dumps(result, indent=2))
    return result


# ---------------------------------------------------------------- CLI

def add_command(sub) -> None:
    p = sub.add_parser("sweep", help="run a grid / Monte Carlo sweep of a scenario (local pool or Dask)",
                       description="Runs every scenario of a sweep file; results.csv/.npz and plots in --out. "
                                   "Rerunning resumes: rows already in results.csv are skipped.")
    p.add_argument("spec", help="sweep .yaml (see drake_mm/sweep.py, diagrams/sweep_gains.yaml)")
    p.add_argument("--out", help="output directory (default out/sweep_<spec name>)")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: in process)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on an existing Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--bench", action="store_true",
                   help="measure runs/s for 1 and 2 local workers and a 2-worker Dask LocalCluster")
    p.add_argument("--bench-runs", type=int, default=None, help="runs per executor for --bench (default all)")
    p.add_argument("--max-runs", type=int, default=DEFAULT_MAX_RUNS, metavar="N",
                   help=f"refuse a sweep of more than N runs, counted from the spec (default {DEFAULT_MAX_RUNS})")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    spec = load_sweep(args.spec)
    out = Path(args.out or f"out/sweep_{Path(args.spec).stem}")
    for option, value in (("--workers", args.workers), ("--max-runs", args.max_runs)):
        if value < 1:
            raise SweepError(option, "", f"is {value}; expected at least 1")
    if args.bench:
        print(json.dumps(bench(spec, out, args.bench_runs), indent=2))
        return 0
    try:
        table = run_sweep(spec, out, workers=args.workers, dask_address=args.dask, plots=not args.no_plots,
                          max_runs=args.max_runs)
    except SweepInterrupted as e:
        print(f"sweep: {e}; the rows so far are in {out / 'results.csv'}; rerun the same command to resume "
              "(interrupted runs are run again)", file=sys.stderr)
        return 1
    status = table.get("status", np.array([]))
    print(f"sweep: {len(status)} rows in {out / 'results.csv'} ({int(np.sum(status == 'ok'))} ok, "
          f"{int(np.sum(status != 'ok'))} failed or invalid); columns also in results.npz")
    return 0


def main(argv=None) -> int:
    from drake_mm.cli import main as cli_main
    return cli_main(["sweep", *(argv or sys.argv[1:])])


__all__ = ["SweepSpec", "RunSpec", "SweepError", "SweepInterrupted", "load_sweep", "count_runs", "check_size",
           "validate_spec", "iter_runs", "expand", "build_override", "scenario_for", "run_one", "run_sweep",
           "load_table", "bench"]
