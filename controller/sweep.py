"""``rolling-contacts sweep SPEC.json``: Monte Carlo and parameter sweeps of the simulator.

A spec names a base scenario, the fields to vary (dotted paths into the
scenario's dict, e.g. ``request.critical_force``, ``initial_offset.1``) on a
grid or as a random sample, and the seeds. Every (point, seed) is one run of
:func:`run_one`, submitted to a ``concurrent.futures`` executor: local
processes by default, a Dask distributed cluster with ``--scheduler ADDRESS``,
or a Dask ``LocalCluster`` started for the sweep with ``--cluster local``.

Spec (JSON)::

    {
      "base": "paper" | "experiment" | "FILE.json" | {Scenario fields, optional "base"},
      "set": {"duration": 1.0, "plant": "mujoco"},          # applied to every run
      "grid": {"request.critical_force": [8, 10, 12]},      # cartesian product, or
      "random": {"samples": 20, "seed": 0,
                 "fields": {"request.friction_coefficient": {"uniform": [0.4, 0.7]},
                            "initial_squeeze": {"choice": [3.0, 4.0]}}},
      "seeds": [0, 1, 2] | {"count": 50, "start": 0},
      "plot": ["max_abs_error_after_1s_y_m", ...],          # metrics to plot ([]: none)
      "reference": {"max_abs_error_after_1s_y_m": 0.016}    # bounds drawn on the plots
    }

The plant is a Scenario field like any other: ``"plant": "mujoco"`` runs on
MuJoCo (:mod:`controller.mujoco_plant`) with ``mujoco`` (its contact settings,
e.g. ``{"impratio": 10}``; too-soft settings make the run fail with the
reason) and ``tactile_sensing`` (``"table1"`` by default on MuJoCo).

Outputs in the output directory: ``runs.jsonl`` (one line per finished run,
appended as runs finish: the resume store, keyed by a hash of the run's
scenario and seed, so a finished run is never run again), ``results.parquet``
and ``results.csv`` (one row per run: ``run_id``, ``run_index``, ``seed``, the
varied parameters, the metrics, ``error``), ``summary.json`` and one PNG per
plotted metric (metric against each varied parameter, every run a dot, the
median and the 10-90 % spread).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import hashlib
import itertools
import json
import math
import signal
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Metrics plotted when the spec names none.
DEFAULT_PLOT = ("max_abs_error_after_1s_x_m", "max_abs_error_after_1s_y_m",
                "max_friction_angle_after_1s_rad", "f_cc_time_constant_s", "slip_events")
#: Columns that measure the machine, not the physics (not compared across executors).
TIMING_COLUMNS = ("wall_time_s", "realtime_ratio")
SAMPLERS = ("uniform", "loguniform", "normal", "choice")


class SweepError(ValueError):
    """A spec or scenario that cannot be swept: names the field and the problem."""


def _require(module: str):
    """Import a module of the ``[sweep]`` extra, or a SweepError naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise SweepError(f"{module} is not installed: pip install 'rolling-contacts[sweep]'") \
            from None


# ------------------------------------------------------------------------- one run


def run_one(scenario: dict, seed: int) -> dict[str, float]:
    """Simulate one scenario dict with one seed; its scalar metrics as floats.

    The one place that calls the simulator: :func:`controller.simulate.simulate` on
    the dict's fields (any plant, ``"plant": "mujoco"`` included) with ``seed``. A bad
    field raises the scenario's one-line error, which becomes the run's ``error``.
    """
    from controller.simulate import simulate

    d = copy.deepcopy(dict(scenario))
    d["seed"] = int(seed)
    d.pop("base", None)  # expanded already
    return scalar_metrics(simulate(d).metrics)


def scalar_metrics(metrics: dict[str, Any]) -> dict[str, float]:
    """Numbers, booleans and short numeric lists (as ``name_0``, ``name_1``) as floats.

    From the event list: ``<kind>_last_end_s``, when the last slip, separation or
    palm-edge event ended [s] (NaN: none), so a table tells a slip at the start
    from one during the motion.
    """
    out: dict[str, float] = {}
    events = metrics.get("events")
    if isinstance(events, list):
        for kind in ("slip", "separation", "palm_edge"):
            ends = [float(e["t_end"]) for e in events if e.get("kind") == kind]
            out[f"{kind}_last_end_s"] = max(ends) if ends else float("nan")
    for k, v in metrics.items():
        if isinstance(v, (bool, np.bool_, int, float, np.integer, np.floating)):
            out[k] = float(v)
        elif isinstance(v, (list, tuple, np.ndarray)) and 0 < len(v) <= 6 and all(
                isinstance(x, (int, float, np.integer, np.floating)) for x in v):
            for j, x in enumerate(v):
                out[f"{k}_{j}"] = float(x)
    return out


# ---------------------------------------------------------------------------- spec


def _base_dict(base) -> dict:
    from controller.simulate import preset
    from planner.errors import PlannerError

    if isinstance(base, str):
        try:
            return preset(base).to_dict()
        except (FileNotFoundError, PlannerError) as exc:
            raise SweepError(f"base: {exc}") from None
    if isinstance(base, dict):
        b = copy.deepcopy(base)
        d = _base_dict(b.pop("base", "paper"))
        for k, v in b.items():
            set_path(d, k, v)
        return d
    raise SweepError(f"base = {base!r}: a preset name, a scenario file or a dict of fields")


def set_path(d: dict, path: str, value) -> None:
    """Set ``d[a][b][...] = value`` for the dotted path ``a.b...`` (integers index lists).

    The top-level key must be a scenario field (or a plant key); inside nested
    dicts (the planner request) new keys are allowed, the planner checks them.
    """
    if not isinstance(path, str) or not path:
        raise SweepError(f"field path {path!r}: a dotted path such as 'request.critical_force'")
    parts = path.split(".")
    if parts[0] not in d:
        raise SweepError(f"field {path!r}: unknown scenario field {parts[0]!r} "
                         f"(known: {', '.join(sorted(d))})")
    node: Any = d
    for i, part in enumerate(parts[:-1]):
        node = _child(node, part, path)
        if not isinstance(node, (dict, list)):
            raise SweepError(f"field {path!r}: {'.'.join(parts[:i + 1])!r} is not a dict or list")
    last = parts[-1]
    if isinstance(node, list):
        idx = _index(node, last, path)
        node[idx] = value
    else:
        node[last] = value


def _index(node: list, part: str, path: str) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise SweepError(f"field {path!r}: {part!r} indexes a list, must be an integer") from None
    if not -len(node) <= idx < len(node):
        raise SweepError(f"field {path!r}: index {idx} out of range (length {len(node)})")
    return idx


def _child(node, part: str, path: str):
    if isinstance(node, list):
        return node[_index(node, part, path)]
    if part not in node:
        raise SweepError(f"field {path!r}: no {part!r} in the scenario")
    if isinstance(node[part], tuple):
        node[part] = list(node[part])
    return node[part]


@dataclass
class Run:
    """One run of a sweep: its index, varied parameters, full scenario dict and seed."""

    index: int
    params: dict[str, Any]
    scenario: dict
    seed: int
    run_id: str = field(init=False)

    def __post_init__(self):
        self.run_id = run_key(self.scenario, self.seed)


def run_key(scenario: dict, seed: int) -> str:
    """Hash of a run's parameters: the whole scenario dict and the seed (16 hex digits)."""
    text = json.dumps({"scenario": scenario, "seed": int(seed)}, sort_keys=True,
                      separators=(",", ":"), default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (tuple, np.ndarray)):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON")


def _seeds(spec) -> list[int]:
    s = spec.get("seeds", [0])
    if isinstance(s, dict):
        try:
            count, start = int(s["count"]), int(s.get("start", 0))
        except (KeyError, TypeError, ValueError):
            raise SweepError("seeds: a list of integers or {\"count\": N, \"start\": S}") from None
        if count < 1:
            raise SweepError(f"seeds.count = {count}: must be >= 1")
        return list(range(start, start + count))
    if not isinstance(s, list) or not s or not all(isinstance(x, int) for x in s):
        raise SweepError("seeds: a non-empty list of integers or {\"count\": N, \"start\": S}")
    return [int(x) for x in s]


def _sample(rng: np.random.Generator, path: str, how) -> Any:
    if not isinstance(how, dict) or len(how) != 1 or next(iter(how)) not in SAMPLERS:
        raise SweepError(f"random.fields[{path!r}]: one of "
                         + ", ".join(f'{{"{k}": ...}}' for k in SAMPLERS))
    kind, arg = next(iter(how.items()))
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            raise SweepError(f"random.fields[{path!r}].choice: a non-empty list")
        return copy.deepcopy(arg[int(rng.integers(len(arg)))])
    try:
        a, b = (float(x) for x in arg)
    except (TypeError, ValueError):
        raise SweepError(f"random.fields[{path!r}].{kind}: two numbers") from None
    if kind == "uniform":
        if not a <= b:
            raise SweepError(f"random.fields[{path!r}].uniform: need low <= high")
        return float(rng.uniform(a, b))
    if kind == "loguniform":
        if not 0 < a <= b:
            raise SweepError(f"random.fields[{path!r}].loguniform: need 0 < low <= high")
        return float(math.exp(rng.uniform(math.log(a), math.log(b))))
    if not b >= 0:
        raise SweepError(f"random.fields[{path!r}].normal: need std >= 0")
    return float(rng.normal(a, b))


def expand(spec: dict) -> tuple[list[Run], list[str]]:
    """The runs of a spec (in order) and the names of the varied parameters."""
    if not isinstance(spec, dict):
        raise SweepError("spec: a JSON object")
    known = {"base", "set", "grid", "random", "seeds", "plot", "reference", "output"}
    ref = spec.get("reference", {})
    if not isinstance(ref, dict) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in ref.values()):
        raise SweepError("reference: an object of metric -> bound (a number)")
    plot = spec.get("plot")
    if plot is not None and (not isinstance(plot, list)
                             or not all(isinstance(m, str) for m in plot)):
        raise SweepError(f"plot: {plot!r}: a list of metric names ([] for no plots)")
    extra = set(spec) - known
    if extra:
        raise SweepError(f"spec: unknown key(s) {', '.join(sorted(extra))} "
                         f"(known: {', '.join(sorted(known))})")
    if "grid" in spec and "random" in spec:
        raise SweepError("spec: give either 'grid' or 'random', not both")
    base = _base_dict(spec.get("base", "paper"))
    for k, v in (spec.get("set") or {}).items():
        set_path(base, k, v)
    points: list[dict[str, Any]] = [{}]
    if "grid" in spec:
        grid = spec["grid"]
        if not isinstance(grid, dict) or not grid:
            raise SweepError("grid: a non-empty object of field -> list of values")
        for k, v in grid.items():
            if not isinstance(v, list) or not v:
                raise SweepError(f"grid[{k!r}]: a non-empty list of values")
        names = list(grid)
        points = [dict(zip(names, combo)) for combo in itertools.product(*grid.values())]
    elif "random" in spec:
        r = spec["random"]
        if not isinstance(r, dict) or not isinstance(r.get("fields"), dict) or not r["fields"]:
            raise SweepError("random: {\"samples\": N, \"seed\": S, \"fields\": {...}}")
        n = r.get("samples")
        if not isinstance(n, int) or n < 1:
            raise SweepError(f"random.samples = {n!r}: a positive integer")
        rng = np.random.default_rng(int(r.get("seed", 0)))
        points = [{k: _sample(rng, k, how) for k, how in r["fields"].items()} for _ in range(n)]
    runs = []
    for point in points:
        sc = copy.deepcopy(base)
        for k, v in point.items():
            set_path(sc, k, v)
        for seed in _seeds(spec):
            s = copy.deepcopy(sc)
            s["seed"] = int(seed)
            runs.append(Run(len(runs), point, s, int(seed)))
    return runs, list(points[0])


# ------------------------------------------------------------------------ execution


@contextlib.contextmanager
def make_executor(scheduler: str | None = None, cluster: str | None = None,
                  workers: int | None = None):
    """A ``concurrent.futures`` executor: local processes, a Dask scheduler, or a LocalCluster."""
    if scheduler and cluster:
        raise SweepError("give either --scheduler or --cluster, not both")
    if scheduler or cluster:
        distributed = _require("distributed")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster

        if cluster not in (None, "local"):
            raise SweepError(f"--cluster {cluster!r}: only 'local' (a Dask LocalCluster)")
        with contextlib.ExitStack() as stack:
            if scheduler:
                client = stack.enter_context(Client(scheduler))
            else:
                lc = stack.enter_context(LocalCluster(
                    n_workers=workers or 2, threads_per_worker=1, processes=True,
                    dashboard_address=None))
                client = stack.enter_context(Client(lc))
            yield client.get_executor(pure=False)
        return
    import multiprocessing

    ex = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        yield ex
    except BaseException:
        # interrupted: drop the queued runs; the running ones end with their run
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _row(run: Run, metrics: dict[str, float] | None, error: str) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": run.run_id, "run_index": run.index, "seed": run.seed}
    for k, v in run.params.items():
        row[k] = v if isinstance(v, (int, float, str, bool)) else json.dumps(v)
    row["error"] = error
    row.update(metrics or {})
    return row


def _guarded(scenario: dict, seed: int) -> tuple[dict[str, float] | None, str]:
    """run_one with the failure of one run as data, not as the end of the sweep."""
    try:
        return run_one(scenario, seed), ""
    except Exception as exc:  # noqa: BLE001 - any failure of one run is recorded with it
        return None, f"{type(exc).__name__}: {exc}".splitlines()[0]


def load_store(path: Path) -> dict[str, dict]:
    """Finished runs of ``runs.jsonl`` by run_id (a truncated last line is ignored)."""
    done: dict[str, dict] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            done[rec["run_id"]] = rec
    return done


@dataclass
class SweepResult:
    rows: list[dict[str, Any]]
    params: list[str]
    ran: int
    reused: int
    paths: list[Path]


def sweep(spec: dict, outdir: Path, executor: Executor | None = None, progress: bool = True,
          retry_failed: bool = False) -> SweepResult:
    """Run every run of ``spec`` not already in ``outdir/runs.jsonl``; write the table and plots."""
    runs, params = expand(spec)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    store = outdir / "runs.jsonl"
    done = load_store(store)
    todo = [r for r in runs if r.run_id not in done
            or (retry_failed and done[r.run_id].get("error"))]
    reused = len(runs) - len(todo)
    if todo:
        own = contextlib.nullcontext(executor) if executor is not None else make_executor()
        with own as ex, store.open("a") as fh:
            futs = {ex.submit(_guarded, r.scenario, r.seed): r for r in todo}
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(todo), desc="sweep", unit="run")
            for fut in as_completed(futs):
                r = futs[fut]
                metrics, error = fut.result()
                rec = {"run_id": r.run_id, "metrics": metrics, "error": error,
                       "seed": r.seed, "params": r.params}
                fh.write(json.dumps(rec, default=_json_default) + "\n")
                fh.flush()
                done[r.run_id] = rec
                if bar is not None:
                    bar.update(1)
            if bar is not None:
                bar.close()
    rows = [_row(r, done[r.run_id]["metrics"], done[r.run_id]["error"]) for r in runs]
    paths = write_table(rows, outdir)
    plot = spec.get("plot")
    paths += plot_sweep(rows, params, list(DEFAULT_PLOT if plot is None else plot), outdir,
                        spec.get("reference"))
    summ = outdir / "summary.json"
    summ.write_text(json.dumps(summary(rows), indent=2, allow_nan=False) + "\n")
    paths.append(summ)
    return SweepResult(rows, params, len(todo), reused, paths)


# --------------------------------------------------------------------------- output


def _columns(rows: list[dict]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    return cols


def to_arrow(rows: list[dict]):
    """One pyarrow Table, one row per run (missing metrics of failed runs are null)."""
    pa = _require("pyarrow")

    cols = _columns(rows)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        if all(v is None or isinstance(v, (int, float)) and not isinstance(v, bool)
               for v in vals) and c not in ("run_id", "error"):
            ints = c in ("run_index", "seed")
            data[c] = pa.array([None if v is None else (int(v) if ints else float(v))
                                for v in vals], type=pa.int64() if ints else pa.float64())
        else:
            data[c] = pa.array(vals)
    return pa.table(data)


def write_table(rows: list[dict], outdir: Path) -> list[Path]:
    pcsv, pq = _require("pyarrow.csv"), _require("pyarrow.parquet")

    table = to_arrow(rows)
    pq_path, csv_path = outdir / "results.parquet", outdir / "results.csv"
    pq.write_table(table, pq_path)
    pcsv.write_csv(table, csv_path)
    return [pq_path, csv_path]


def _numbers(rows, key) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows], float)


def summary(rows: list[dict]) -> dict[str, Any]:
    """Per metric: count of finite values, mean, std, min, 10/50/90 % quantiles, max."""
    cols = [c for c in _columns(rows) if c not in ("run_id", "run_index", "seed", "error")]
    out: dict[str, Any] = {"runs": len(rows), "failed": sum(bool(r.get("error")) for r in rows),
                           "metrics": {}}
    for c in cols:
        try:
            v = _numbers(rows, c)
        except (TypeError, ValueError):
            continue
        v = v[np.isfinite(v)]
        if len(v) == 0:
            continue
        q10, q50, q90 = np.quantile(v, [0.1, 0.5, 0.9])
        out["metrics"][c] = {"count": len(v), "mean": float(v.mean()), "std": float(v.std()),
                             "min": float(v.min()), "q10": float(q10), "median": float(q50),
                             "q90": float(q90), "max": float(v.max())}
    return out


def plot_sweep(rows: list[dict], params: list[str], metrics: list[str], outdir: Path,
               reference: dict[str, float] | None = None) -> list[Path]:
    """One PNG per metric: the metric against each varied parameter, with spread.

    Every run is a dot; for each distinct parameter value (or, for a sampled
    continuous parameter, each of up to 8 bins) the median is a line and the
    10-90 % range a band. A sweep over seeds only shows the metric's
    distribution (histogram, median, 10 and 90 %). ``reference`` draws a bound
    per metric (e.g. the paper's +-1.0 cm) and counts the runs within it.
    """
    if not metrics:  # "plot": [] -- no figure, and no matplotlib to import for none
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = [p for p in params if _is_numeric(rows, p)]
    reference = reference or {}
    paths = []
    for m in metrics:
        y = _numbers(rows, m) if all(m in r or r.get("error") for r in rows) else None
        if y is None or not np.any(np.isfinite(y)):
            continue
        fin = y[np.isfinite(y)]
        title = f"{m}: {len(fin)} runs"
        if m in reference:
            title += f", {int(np.sum(np.abs(fin) <= reference[m]))} within {reference[m]:g}"
        fig, axes = plt.subplots(1, max(len(xs), 1), figsize=(4.2 * max(len(xs), 1), 3.4),
                                 squeeze=False)
        if not xs:  # seeds only: the distribution
            ax = axes[0][0]
            ax.hist(fin, bins=min(20, max(5, len(fin) // 3)), color="tab:blue", alpha=0.6,
                    label="runs")
            q10, q50, q90 = np.quantile(fin, [0.1, 0.5, 0.9])
            ax.axvline(q50, color="tab:orange", lw=2, label="median")
            ax.axvspan(q10, q90, color="tab:orange", alpha=0.15, label="10-90 %")
            ax.set_xlabel(m)
            ax.set_ylabel("runs")
        for ax, p in zip(axes[0], xs):
            x = _numbers(rows, p)
            ok = np.isfinite(x) & np.isfinite(y)
            ax.plot(x[ok], y[ok], "o", ms=3.5, alpha=0.45, color="tab:blue", label="runs")
            centres, lo, med, hi = _spread(x[ok], y[ok])
            if len(centres):
                ax.fill_between(centres, lo, hi, color="tab:orange", alpha=0.25,
                                label="10-90 %")
                ax.plot(centres, med, "-", color="tab:orange", lw=2, label="median")
            ax.set_xlabel(p)
            ax.set_ylabel(m)
        for ax in axes[0]:
            if m in reference:
                line = ax.axvline if not xs else ax.axhline
                line(reference[m], color="tab:red", ls="--", lw=1.5, label="reference")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        import textwrap

        fig.suptitle("\n".join(textwrap.wrap(title, 60)), fontsize=10)  # long metric names
        fig.tight_layout()
        path = outdir / f"sweep_{m}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _is_numeric(rows, p) -> bool:
    return all(isinstance(r.get(p), (int, float)) and not isinstance(r.get(p), bool)
               for r in rows)


def _spread(x: np.ndarray, y: np.ndarray):
    if len(x) == 0:
        return (np.array([]),) * 4
    values = np.unique(x)
    if len(values) <= 12:
        groups = [(v, y[x == v]) for v in values]
    else:
        edges = np.quantile(x, np.linspace(0, 1, 9))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 7)
        groups = [(float(np.median(x[idx == b])), y[idx == b]) for b in range(8)
                  if np.any(idx == b)]
    c = np.array([g[0] for g in groups])
    q = np.array([np.quantile(g[1], [0.1, 0.5, 0.9]) for g in groups])
    return c, q[:, 0], q[:, 1], q[:, 2]


# ------------------------------------------------------------------------------ CLI


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``rolling-contacts`` subcommands (entry point ``sweep``)."""
    p = subparsers.add_parser(
        "sweep", help="run a grid or random sample of scenarios and seeds (Monte Carlo)",
        description="Sweep scenario fields (dotted paths) and seeds on local processes or "
                    "a Dask cluster; writes results.parquet/.csv (one row per run), "
                    "summary.json and plots. Resumable: finished runs are not re-run.")
    p.add_argument("spec", type=Path, help="sweep spec JSON (see controller/sweep.py)")
    p.add_argument("-o", "--output", type=Path,
                   help="output directory (default: the spec's 'output')")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (tcp://...)")
    p.add_argument("--cluster", choices=["local"], help="start a Dask LocalCluster")
    p.add_argument("--workers", type=int, help="worker processes (default: CPUs; LocalCluster 2)")
    p.add_argument("--retry-failed", action="store_true", help="re-run runs that failed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_sweep(args) -> int:
    try:
        try:
            spec = json.loads(args.spec.read_text())
        except OSError as exc:
            raise SweepError(f"cannot read {args.spec}: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise SweepError(f"{args.spec} is not JSON: {exc}") from None
        out = args.output or (Path(spec["output"]) if isinstance(spec, dict)
                              and spec.get("output") else None)
        if out is None:
            raise SweepError("no output directory: give -o or the spec's 'output'")
        if args.workers is not None and args.workers < 1:
            raise SweepError(f"--workers {args.workers}: must be >= 1")
        expand(spec)  # check the whole spec before starting any worker
        previous = signal.signal(signal.SIGTERM, _interrupt)  # a kill ends it like Ctrl-C
        try:
            with make_executor(args.scheduler, args.cluster, args.workers) as ex:
                res = sweep(spec, out, ex, progress=not args.no_progress,
                            retry_failed=args.retry_failed)
        finally:
            signal.signal(signal.SIGTERM, previous)
    except SweepError as exc:
        print(f"rolling-contacts sweep: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        n = len(load_store(Path(out) / "runs.jsonl"))
        print(f"rolling-contacts sweep: interrupted; {n} finished runs are kept in {out}/"
              "runs.jsonl, the same command resumes", file=sys.stderr)
        return 130
    failed = sum(bool(r["error"]) for r in res.rows)
    print(f"{len(res.rows)} runs ({res.ran} run now, {res.reused} reused), {failed} failed; "
          f"wrote {len(res.paths)} files to {out}/")
    return 0 if failed == 0 else 1
