"""Parameter sweeps of the walk on Dask: a grid and Monte Carlo draws over any ``Params`` key.

A spec (TOML, :func:`load_spec`) has a ``[sweep]`` table: keys with a dot name a parameter
(``"trunk.mass_kg"``, units at the edge as in parameter files, e.g. ``"cylinder.bore_mm"``); a list
is a grid axis, a table ``{dist = "uniform", low, high}`` (or ``{dist = "normal", mean, std}``, or
``{dist = "integers", low, high}``, whole numbers in ``[low, high)`` such as seeds) a random one.
Keys without a dot are options: ``steps`` (per walk), ``chamber``, ``samples`` (draws per grid
point), ``seed``, ``params`` (the design or parameter file the cases start from; default the
command's ``--params``) and ``plan``. The cases are the grid's product, each with ``samples`` draws
of the random keys (one case per grid point when there are none).

``plan`` says which robot the valve program is planned for. ``"case"`` (the default): each case's
own, as a designer sweeping a parameter would re-plan. ``"nominal"``: the base parameters', for
every case: the stages are optimised and the program laid out once, on the nominal robot, and each
case's parameters change only the twin that runs it (an open-loop program's robustness).

:func:`run` walks every case (:func:`cruise.walk`) on a Dask client. The four optimised stages are
computed once per distinct set of the parameters they depend on (all but :data:`WALK_ONLY`; once in
all with ``plan = "nominal"``) and shared by the cases. Each finished case is written to ``<out>/cases/<id>.json`` as it arrives, so
an interrupted sweep resumes where it stopped (a case's id hashes its inputs and the options);
at the end all cases go to one Parquet table, one row per case: the inputs, then the walk's
:data:`OUTPUTS` (or the error that stopped the case).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from phr_sim import params as params_mod
from phr_sim.errors import ParameterError, PhrError, RecordError
from phr_sim.inputs import as_float, read_text
from phr_sim.params import DEFAULT, Params
from phr_sim.pneumatics.chamber import CHAMBER_MODELS

#: Parameters the stages do not depend on: the floor's friction and the hardware's errors act only
#: in the walk.
WALK_ONLY = ("foot.friction", "valve.level_error_std_Pa", "valve.switch_jitter_std_s", "valve.error_seed")
#: The output columns of each case's row and their types (``error``: the error that stopped the case).
OUTPUTS = {"distance_m": "float", "distance_per_step_m": "float", "heading_drift_deg": "float", "gas_kg": "float",
           "gas_per_m_kg": "float", "range_m": "float", "range_adiabatic_m": "float", "max_roll_deg": "float",
           "max_pitch_deg": "float", "trunk_drop_mm": "float", "trunk_clearance_m": "float", "fell": "bool",
           "regulators_below_valve_min": "int", "wall_s": "float", "error": "string"}
#: The ways a sweep plans its valve programs (module docstring).
PLANS = ("case", "nominal")
#: The most cases a sweep may have (its cases are listed before any runs).
MAX_CASES = 100_000
_OPTIONS = {"steps": 2, "chamber": "iso6358", "samples": 1, "seed": 0, "params": "", "plan": "case"}

EXAMPLE = '''\
# phr sweep spec: every case walks `steps` steps; results go to Parquet (one row per case).
[sweep]
steps = 2               # steps per walk
chamber = "iso6358"     # chamber model (iso6358, iso6358-python, lag)
samples = 4             # Monte Carlo draws per grid point
seed = 1                # seed of the draws
plan = "case"           # plan the valve program per case ("case") or once on the nominal robot ("nominal")

# A list is a grid axis (all combinations are walked); keys carry units as in --params files.
"trunk.mass_kg" = [25, 30]
# A table is a random axis: uniform between low and high, normal with mean and std, or whole
# numbers in [low, high) (seeds of the hardware's errors, recorded with every case).
"foot.friction" = { dist = "uniform", low = 0.6, high = 1.2 }
'''


@dataclass(frozen=True)
class Dist:
    """A random axis: ``uniform`` on [a, b] (low, high), ``normal`` (a = mean, b = std) or
    ``integers`` in [a, b)."""

    kind: str
    a: float
    b: float

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "integers":
            return float(rng.integers(int(self.a), int(self.b)))
        return float(rng.uniform(self.a, self.b) if self.kind == "uniform" else rng.normal(self.a, self.b))


@dataclass(frozen=True)
class Spec:
    """A parsed sweep: grid axes, random axes and the options (see the module docstring)."""

    grid: tuple[tuple[str, tuple[float, ...]], ...]
    random: tuple[tuple[str, Dist], ...]
    steps: int = 2
    chamber: str = "iso6358"
    samples: int = 1
    seed: int = 0
    params: str = ""  # the design or parameter file of the base parameters ("": the command's)
    plan: str = "case"  # PLANS


def _dist(key: str, table: dict) -> Dist:
    kind = table.get("dist")
    need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "integers": ("low", "high")}.get(kind)
    if need is None:
        raise ParameterError(f"sweep key {key!r}: unknown distribution", value=kind, allowed="'uniform', 'normal' or 'integers'")
    if set(table) != {"dist", *need} or not all(isinstance(table[k], (int, float)) and not isinstance(table[k], bool)
                                                for k in need):
        raise ParameterError(f"sweep key {key!r}: a {kind} axis takes the numbers {' and '.join(need)}", value=table)
    a, b = (as_float(table[k], f"sweep key {key!r}") for k in need)
    # numpy draws uniform numbers where high - low is finite, and integers within int64
    if not (math.isfinite(a) and math.isfinite(b)) or (kind == "uniform" and not math.isfinite(b - a)) \
            or (kind != "normal" and not a < b) \
            or (kind == "normal" and not b > 0) \
            or (kind == "integers" and not (a.is_integer() and b.is_integer() and -2.0**63 <= a and b <= 2.0**63)):
        raise ParameterError(f"sweep key {key!r}: bad bounds", value=(a, b),
                             allowed={"uniform": "finite low < high, high - low finite", "normal": "finite mean, std > 0",
                                      "integers": "whole numbers low < high within +-2^63"}[kind])
    return Dist(kind, a, b)


def parse_spec(table: dict) -> Spec:
    """The :class:`Spec` of a parsed TOML document's ``[sweep]`` table (checked)."""
    sweep = table.get("sweep")
    if not isinstance(sweep, dict):
        raise ParameterError("a sweep spec needs a [sweep] table", hint="phr sweep --example prints one")
    grid, random, options = [], [], dict(_OPTIONS)
    for key, value in sweep.items():
        if "." not in key:
            if key not in _OPTIONS:
                raise ParameterError(f"unknown sweep option {key!r}", allowed=", ".join(_OPTIONS),
                                     hint="parameter keys name their section: \"trunk.mass_kg\"")
            if not isinstance(value, type(_OPTIONS[key])) or isinstance(value, bool):
                raise ParameterError(f"sweep option {key!r} must be a {type(_OPTIONS[key]).__name__}", value=value)
            options[key] = value
        elif isinstance(value, list):
            if not value or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ParameterError(f"sweep key {key!r}: a grid axis is a non-empty list of numbers", value=value)
            grid.append((key, tuple(as_float(v, f"sweep key {key!r}") for v in value)))
        elif isinstance(value, dict):
            random.append((key, _dist(key, value)))
        else:
            raise ParameterError(f"sweep key {key!r} must be a list (grid) or a table (distribution)", value=value)
    if not grid and not random:
        raise ParameterError("the sweep names no parameter", hint="add e.g. \"trunk.mass_kg\" = [25, 30]")
    from phr_sim.analysis.cruise import STEPS_RANGE

    if not STEPS_RANGE[0] <= options["steps"] <= STEPS_RANGE[1]:
        raise ParameterError("sweep steps out of range", value=options["steps"], allowed=f"{STEPS_RANGE[0]} to {STEPS_RANGE[1]} (a walk's)")
    if options["seed"] < 0:
        raise ParameterError("sweep seed must be >= 0", value=options["seed"])
    n_cases = math.prod(len(values) for _, values in grid) * (options["samples"] if random else 1)
    if not options["samples"] >= 1 or n_cases > MAX_CASES:
        raise ParameterError("sweep too large or empty: samples >= 1, and the grid's points times the samples at most "
                             f"{MAX_CASES}", value=f"samples {options['samples']}, {n_cases} cases", allowed=f"1 to {MAX_CASES} cases")
    if options["chamber"] not in CHAMBER_MODELS:
        raise ParameterError("unknown chamber model", value=options["chamber"], allowed=", ".join(CHAMBER_MODELS))
    if options["plan"] not in PLANS:
        raise ParameterError("unknown sweep plan", value=options["plan"], allowed=", ".join(PLANS))
    spec = Spec(tuple(grid), tuple(random), **options)
    case_params(base_params(spec), cases(spec)[0])  # every key names a parameter, and its value is allowed
    return spec


def base_params(spec: Spec, default: Params = DEFAULT) -> Params:
    """The parameters a sweep's cases start from: the spec's ``params`` file or design, else ``default``."""
    return params_mod.load(spec.params) if spec.params else default


def load_spec(path: str | Path) -> Spec:
    """The sweep spec in the TOML file at ``path``."""
    path = Path(path)
    text = read_text(path, "sweep spec")
    try:
        return parse_spec(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"sweep spec {str(path)!r} is not valid TOML: {exc}") from None


def cases(spec: Spec) -> list[dict[str, float]]:
    """Every case of the sweep, as ``{key: value}`` in the spec's units (grid first, then draws)."""
    rng = np.random.default_rng(spec.seed)
    keys = [k for k, _ in spec.grid]
    out = []
    for point in itertools.product(*(values for _, values in spec.grid)):
        for _ in range(spec.samples if spec.random else 1):
            case = dict(zip(keys, point))
            case.update({k: d.draw(rng) for k, d in spec.random})
            out.append(case)
    return out


def case_id(case: dict[str, float], spec: Spec) -> str:
    """A stable name of a case: a hash of its inputs, the steps, the chamber model, the base
    parameters' file and the plan."""
    text = json.dumps({"inputs": case, "steps": spec.steps, "chamber": spec.chamber, "params": spec.params,
                       "plan": spec.plan}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def case_params(base: Params, case: dict[str, float]) -> Params:
    """``base`` with a case's values applied (checked like a parameter file)."""
    nested: dict[str, dict[str, float]] = {}
    for key, value in case.items():
        section, _, name = key.partition(".")
        nested.setdefault(section, {})[name] = value
    return params_mod.with_overrides(base, nested)


def stage_params(*, params: Params) -> Params:
    """``params`` with the :data:`WALK_ONLY` parameters at their defaults: cases with equal
    stage parameters share one optimisation."""
    for key in WALK_ONLY:
        section, _, name = key.partition(".")
        part = getattr(params, section)
        params = replace(params, **{section: replace(part, **{name: getattr(getattr(DEFAULT, section), name)})})
    return params


def _stages(*, params: Params):
    from phr_sim.optimal.stages import optimise_gait

    try:
        return optimise_gait(params)
    except PhrError as exc:
        return exc


def walk_case(stages, steps: int, chamber: str, *, params: Params, plan: Params | None = None) -> dict[str, Any]:
    """One case's outputs (:data:`OUTPUTS`, or its error): ``params`` walks the program planned for
    ``plan`` (:func:`cruise.walk`); runs on a worker."""
    from phr_sim.analysis import acceptance, cruise

    if isinstance(stages, PhrError):
        return {"error": f"stages: {stages}"}
    try:
        w = cruise.walk(stages, steps, params=params, chamber=chamber, plan=plan)
    except PhrError as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    out = {k: getattr(w, k) for k in OUTPUTS if hasattr(w, k)}
    out.update(distance_per_step_m=w.distance_m / w.steps, fell=acceptance.fell(w))
    return out


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run` did: cases in all, walked now, kept from before, those of all that ended in
    an error (their ``error`` column says which); the Parquet table."""

    cases: int
    walked: int
    skipped: int
    stage_sets: int
    parquet: Path
    wall_s: float
    failed: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"cases": self.cases, "walked": self.walked, "skipped": self.skipped, "failed": self.failed,
                "stage_sets": self.stage_sets, "wall_s": self.wall_s, "files": {"parquet": str(self.parquet)}}


def run(spec: Spec, out_dir: str | Path, client, *, params: Params = DEFAULT, limit: int | None = None,
        on_case: Callable[[str, dict], None] | None = None) -> SweepResult:
    """Walk the spec's cases (the first ``limit``) on the Dask ``client``; write ``out_dir``.

    The cases start from the spec's ``params`` (:func:`base_params`), else from ``params``. Cases
    already in ``<out_dir>/cases`` are skipped; ``on_case(id, row)`` sees each new one. Returns when
    all are written and the Parquet table ``<out_dir>/sweep.parquet`` holds them all.
    """
    import time

    from distributed import as_completed

    start = time.perf_counter()
    params = base_params(spec, params)
    out = Path(out_dir)
    done_dir = out / "cases"
    try:
        done_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordError(f"cannot write the sweep's folder {str(done_dir)!r}", hint=exc.strerror or str(exc)) from None
    todo = cases(spec)[:limit]
    ids = [case_id(c, spec) for c in todo]
    fresh = [(i, c) for i, c in zip(ids, todo) if _finished(done_dir, i) is None]
    stage_futures, futures = {}, {}
    nominal = params if spec.plan == "nominal" else None
    for i, c in fresh:
        try:
            p = case_params(params, c)
        except ParameterError as exc:  # e.g. a normal draw outside the parameter's range
            _save(done_dir, {"case": i, **c, "error": f"ParameterError: {exc}"}, on_case)
            continue
        key = stage_params(params=p) if nominal is None else nominal
        if key not in stage_futures:
            stage_futures[key] = client.submit(_stages, params=key, pure=False)
        futures[client.submit(walk_case, stage_futures[key], spec.steps, spec.chamber, params=p, plan=nominal,
                              pure=False)] = (i, c)
    for future in as_completed(futures):
        i, c = futures[future]
        _save(done_dir, {"case": i, **c, **future.result()}, on_case)
    rows = [_finished(done_dir, i) for i in ids]
    parquet = _write_table(out / "sweep.parquet", rows, [k for k, _ in spec.grid + spec.random])
    return SweepResult(len(todo), len(fresh), len(todo) - len(fresh), len(stage_futures), parquet,
                       time.perf_counter() - start, failed=sum(bool(r.get("error")) for r in rows))


def _finished(done_dir: Path, case: str) -> dict | None:
    """Case ``case``'s row as an earlier run saved it, None where there is none or it is not one
    (a file emptied or edited since: the case runs again)."""
    try:
        row = json.loads((done_dir / f"{case}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and row.get("case") == case else None


def _save(done_dir: Path, row: dict, on_case) -> None:
    """Write a finished case atomically (a resumed sweep never reads half a file)."""
    tmp = done_dir / f"{row['case']}.json.tmp"
    tmp.write_text(json.dumps(row), encoding="utf-8")
    tmp.replace(done_dir / f"{row['case']}.json")
    if on_case is not None:
        on_case(row["case"], row)


def _write_table(path: Path, rows: list[dict], inputs: list[str]) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {"case": pa.array([r["case"] for r in rows], pa.string())}
    for k in inputs:
        columns[k] = pa.array([r[k] for r in rows], pa.float64())
    types = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "string": pa.string()}
    for k, kind in OUTPUTS.items():
        columns[k] = pa.array([r.get(k) for r in rows], types[kind])
    pq.write_table(pa.table(columns), path)
    return path
