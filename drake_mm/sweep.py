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
field (model_mismatch.mass_scale: 1.5) means that one value for all. Each run's
override is YAML text merged over the base with load_scenario's validation, so
an invalid sampled value is a row with status "invalid". Rows are appended to
<out>/results.csv as runs finish and keyed by run_id (a hash of the varied values
and seed): a rerun skips the rows already there. At the end the table is also
written as results.npz (columns; and results.parquet if pyarrow is installed)
and plotted.
"""

import copy
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import multiprocessing
import sys
import time
import typing
import warnings
from pathlib import Path

import numpy as np
import yaml

from drake_mm.schema_check import InputError

SUMMARY_COLUMNS = ("final_task_error_norm", "peak_task_error_norm", "max_constraint_residual",
                   "saturation_time_s", "failure_time_s", "sim_time_s", "wall_time_s", "steps",
                   "derivative_evaluations", "model_mismatch", "model_mismatch_fields")
ID_COLUMNS = ("run_id", "index", "sample", "seed")
STATUS_COLUMNS = ("status", "reason", "run_wall_s")
DISTRIBUTIONS = ("uniform", "normal")
TEXT_COLUMNS = ("run_id", "status", "reason", "model_mismatch_fields")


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
    if text is None:
        path = Path(path_or_text)
        if not path.is_file():
            raise SweepError(str(path), "", "file does not exist; expected a sweep .yaml")
        source, text, base_dir = str(path), path.read_text(), path.parent
    else:
        source, base_dir = str(path_or_text), None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SweepError(source, "", f"is not valid YAML ({' '.join(str(e).split())})") from None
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
        if isinstance(value, bool) or not isinstance(value, int) or value < (0 if key == "seed" else 1):
            raise SweepError(source, key, f"is {value!r}; expected an integer >= {0 if key == 'seed' else 1}")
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
    if not grid and not random:
        raise SweepError(source, "", "varies nothing; expected a grid and/or random section")
    return SweepSpec(scenario=scenario, scenario_text=scenario_text, seed=int(data.get("seed", 0)),
                     samples=int(data.get("samples", 1)), grid=grid, random=random, source=source)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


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

def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run: grid combinations x samples, random values drawn from (seed, sample)."""
    grid_paths = list(spec.grid)
    combos = list(itertools.product(*(spec.grid[p] for p in grid_paths))) if grid_paths else [()]
    samples = spec.samples if spec.random else 1
    draws = []
    for s in range(samples):
        rng = np.random.default_rng([spec.seed, s])   # the same draws at every grid point
        row = {}
        for path, dist in spec.random.items():
            (kind, (a, b)), = dist.items()
            row[path] = float(rng.uniform(a, b) if kind == "uniform" else rng.normal(a, b))
        draws.append(row)
    runs = []
    for combo in combos:
        for s, draw in enumerate(draws):
            values = {**dict(zip(grid_paths, combo)), **draw}
            key = json.dumps({"values": values, "seed": spec.seed, "sample": s,
                              "scenario": spec.scenario, "text": spec.scenario_text}, sort_keys=True)
            run_id = hashlib.sha1(key.encode()).hexdigest()[:12]
            runs.append(RunSpec(run_id=run_id, index=len(runs), sample=s, seed=spec.seed, values=values,
                                scenario=spec.scenario, scenario_text=spec.scenario_text))
    return runs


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
    from drake_mm.scenario import cached_description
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
                value = [value]   # one value for all (mismatch scales), or a 1-list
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


def _set(tree: dict, parts, value):
    for p in parts[:-1]:
        tree = tree.setdefault(p, {})
    tree[parts[-1]] = value


# ---------------------------------------------------------------- executing one run (in any process)

_BASES: dict = {}   # per worker: (scenario, scenario_text) -> the loaded base Scenario


def _base_scenario(name, text):
    from drake_mm.scenario import load_scenario
    key = (name, text)
    if key not in _BASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _BASES[key] = load_scenario(name, text)
    return _BASES[key]


def scenario_for(run: RunSpec):
    """The validated Scenario of one run (raises ScenarioError/SweepError)."""
    from drake_mm.scenario import merge_scenario_text
    base = _base_scenario(run.scenario, run.scenario_text)
    text = json.dumps(build_override(base, run.values))
    return merge_scenario_text(base, text, f"sweep run {run.run_id} {json.dumps(run.values)}")


def run_one(run: RunSpec) -> dict:
    """One row: ids, varied values, status, reason and the summary's numbers. Never raises."""
    from drake_mm.simulate import run_scenario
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
    import drake_mm.simulate  # noqa: F401
    warnings.simplefilter("ignore")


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
    """results.csv, appended (and flushed) one row at a time."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = path, columns
        existing = read_rows(path)
        if path.is_file():
            with open(path, newline="") as f:
                header = next(csv.reader(f), None)
            if header and header != columns:
                raise SweepError(str(path), "", f"has columns {header}; expected {columns} (another sweep's "
                                 "table? use another --out)")
            # Rewrite without a torn last line, so appends start on a fresh line.
            with open(path, "w", newline="") as f:
                w = csv.DictWriter(f, columns)
                w.writeheader()
                w.writerows(existing)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="") as f:
                csv.DictWriter(f, columns).writeheader()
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


def load_table(out_dir) -> dict:
    """The sweep's table as columns (numpy arrays), sorted by run index."""
    rows = sorted(read_rows(Path(out_dir) / "results.csv"), key=lambda r: int(r["index"]))
    if not rows:
        return {}
    columns = {}
    for name in rows[0]:
        if name in TEXT_COLUMNS:
            columns[name] = np.array([r[name] for r in rows])
            continue
        values = [_typed(r[name]) for r in rows]
        if all(isinstance(v, (int, float, bool)) or v is None for v in values) and \
                any(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            columns[name] = np.array([math.nan if v is None else float(v) for v in values])
        else:
            columns[name] = np.array(["" if v is None else str(v) for v in values])
    return columns


def write_columnar(out_dir) -> list[Path]:
    """results.npz (always) and results.parquet (when pyarrow is installed)."""
    out_dir = Path(out_dir)
    table = load_table(out_dir)
    written = [out_dir / "results.npz"]
    np.savez(written[0], **table)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:   # the `dask` extra brings pyarrow; without it the .npz is the columnar table
        return written
    pq.write_table(pa.table({k: v.tolist() for k, v in table.items()}), out_dir / "results.parquet")
    return written + [out_dir / "results.parquet"]


def _numeric(column: np.ndarray):
    """A plottable x: numbers as they are; a list-valued parameter by its first entry."""
    if column.dtype.kind == "f":
        return column
    try:
        return np.array([json.loads(v)[0] if v.startswith("[") else float(v) for v in column], float)
    except (ValueError, TypeError, IndexError):
        return None


def plot_table(out_dir, spec: SweepSpec) -> list[Path]:
    """error_vs_<param>.png for each parameter, and heatmap.png for a 2-D grid."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    table = load_table(out_dir)
    if not table:
        return []
    ok = table["status"] == "ok"
    paths = []
    for param in spec.parameters:
        x = _numeric(table[param])
        if x is None:
            continue
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for name, marker in (("final_task_error_norm", "o"), ("peak_task_error_norm", "^")):
            ax.scatter(x[ok], table[name][ok], marker=marker, label=name.replace("_", " "))
        if np.any(~ok):
            ax.scatter(x[~ok], np.zeros(np.sum(~ok)), marker="x", color="red", label="failed / invalid")
        ax.set_xlabel(param)
        ax.set_ylabel("task error norm")
        ax.legend(fontsize=7)
        fig.tight_layout()
        safe = "".join(c if c.isalnum() else "_" for c in param)
        paths.append(out_dir / f"error_vs_{safe}.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    if len(spec.grid) == 2 and not spec.random:
        (pa, va), (pb, vb) = spec.grid.items()
        grid = np.full((len(va), len(vb)), math.nan)
        key_a, key_b = [json.dumps(v) if isinstance(v, list) else v for v in va], \
                       [json.dumps(v) if isinstance(v, list) else v for v in vb]
        for i, row_a in enumerate(table[pa]):
            a, b = _typed(str(row_a)), _typed(str(table[pb][i]))
            if a in key_a and b in key_b and ok[i]:
                grid[key_a.index(a), key_b.index(b)] = table["peak_task_error_norm"][i]
        fig, ax = plt.subplots(figsize=(5, 4))
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(vb)), [str(v) for v in vb], fontsize=7)
        ax.set_yticks(range(len(va)), [str(v) for v in va], fontsize=7)
        ax.set_xlabel(pb)
        ax.set_ylabel(pa)
        fig.colorbar(im, ax=ax, label="peak task error norm (blank: failed)")
        fig.tight_layout()
        paths.append(out_dir / "heatmap.png")
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)
    return paths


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
        if not self.quiet:
            print(file=self.stream, flush=True)


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _execute(runs, workers: int, dask_address, on_row, client=None):
    if not runs:
        return
    if client is not None or dask_address:
        from distributed import Client, as_completed
        own = client is None
        client = Client(dask_address) if own else client
        try:
            client.run(_worker_init)   # imports once per worker, before any run is timed
            futures = client.map(run_one, runs, pure=False, key=[f"drake_mm-run-{r.run_id}" for r in runs])
            for future in as_completed(futures):
                on_row(future.result())
        finally:
            if own:
                client.close()
    elif workers > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        with ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=_worker_init) as pool:
            futures = [pool.submit(run_one, r) for r in runs]
            for future in as_completed(futures):
                on_row(future.result())
    else:
        for r in runs:
            on_row(run_one(r))


def run_sweep(spec: SweepSpec, out_dir, workers: int = 1, dask_address: str | None = None, client=None,
              plots: bool = True, quiet: bool = False, stream=sys.stderr, limit: int | None = None,
              finish_times: list | None = None) -> dict:
    """Runs every run not yet in <out_dir>/results.csv; returns the table (columns).

    Args:
        workers: >1 runs on a local process pool (forkserver/spawn); 1 runs in this process.
        dask_address / client: run on an existing Dask distributed scheduler instead.
        limit: run at most this many of the missing runs (for tests of resuming).
        finish_times: if given, receives time.perf_counter() as each run completes (for `bench`).
    """
    out_dir = Path(out_dir)
    runs = expand(spec)
    table = _Table(out_dir / "results.csv", columns_for(spec))
    todo = [r for r in runs if r.run_id not in table.done]
    if limit is not None:
        todo = todo[:limit]
    progress = _Progress(len(runs), len(runs) - len([r for r in runs if r.run_id not in table.done]), stream, quiet)

    def on_row(row):
        table.append(row)
        progress.update(row)
        if finish_times is not None:
            finish_times.append(time.perf_counter())
    try:
        _execute(todo, workers, dask_address, on_row, client)
    finally:
        table.close()
        progress.finish()
    (out_dir / "sweep.json").write_text(json.dumps(dataclasses.asdict(spec), indent=2))
    write_columnar(out_dir)
    if plots:
        plot_table(out_dir, spec)
    return load_table(out_dir)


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
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    spec = load_sweep(args.spec)
    out = Path(args.out or f"out/sweep_{Path(args.spec).stem}")
    if args.workers < 1:
        raise SweepError("--workers", "", f"is {args.workers}; expected at least 1")
    if args.bench:
        print(json.dumps(bench(spec, out, args.bench_runs), indent=2))
        return 0
    table = run_sweep(spec, out, workers=args.workers, dask_address=args.dask, plots=not args.no_plots)
    status = table.get("status", np.array([]))
    print(f"sweep: {len(status)} rows in {out / 'results.csv'} ({int(np.sum(status == 'ok'))} ok, "
          f"{int(np.sum(status != 'ok'))} failed or invalid); columns also in results.npz")
    return 0


def main(argv=None) -> int:
    from drake_mm.cli import main as cli_main
    return cli_main(["sweep", *(argv or sys.argv[1:])])


__all__ = ["SweepSpec", "RunSpec", "SweepError", "load_sweep", "expand", "build_override", "scenario_for",
           "run_one", "run_sweep", "load_table", "bench"]
