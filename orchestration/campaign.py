"""Robustness campaigns: one scenario, many cases with dispersed parameters, run in parallel.

``hsv-cosim campaign SCENARIO -o DIR [--workers N] [--scheduler ADDRESS] [--cases N] [--restart]``
runs :func:`run_campaign`.  The scenario's ``[campaign]`` section
(:mod:`orchestration.campaign_schema`) names the dispersed parameters and their distributions,
the number of cases, the seed and the pass/fail criteria.

Plan.  Every case is drawn up front (:func:`sample_plan`) from one
``numpy.random.Generator(PCG64(seed))``: a (cases x dispersions) block of 53-bit integers, case
after case, each dispersion in file order, turned into a uniform in (0, 1) and through the
inverse CDF into the sample (one uniform per value, for every distribution).  Case i's values
therefore depend only on the seed and the dispersions -- not on the worker count, on the order
in which cases finish, on a resume, or on ``--cases`` (the first N cases of the file's plan).
A sensor component (``fmu = "sensor"``) gets ``noise_seed`` = a function of (seed, case index,
component), so its noise differs between cases and repeats with the case.  The cases whose
histories are kept even if they pass (``keep_sample``) are drawn up front too.  The plan goes
to ``DIR/plan.json`` with a *fingerprint*: the SHA-256 of the validated scenario (without
``campaign.cases`` and ``max_cases_per_worker``) and of the FMUs' source hashes.

A case is the base scenario with the case's values set on its components (a value replaces
the scenario's own setting of the same parameter; ``_ft``/``_deg`` keys are taken by their SI
name), written out as a complete scenario file (``scenario.toml``, runnable alone with
``hsv-cosim run``) and run by :func:`orchestration.run.run_scenario` in a worker process, in a
temporary folder.  The variables the criteria, the metrics and the compact history need are
added to the scenario's output selection.  The worker evaluates the criteria on the recorded
output grid, computes the tracking metrics (:func:`hsv_components.reference.tracking_metrics`:
per command, settling of M (0.01) and gamma (0.01 deg), time at the phi and elevator limits,
peak |alpha - alpha_r|) and down-samples M, gamma, alpha, delta_e, phi onto
``history_interval_s`` (NaN after a run that stopped early); it returns all of that (and the
run's files if the case is kept) -- a pure function of the case, so the same code runs in a
local process pool and on a Dask cluster.  The parent is the only writer of ``DIR``.

Criteria (all evaluated on the output times):

* ``band``: |y - target| <= tolerance at every output time in [from_time_s, to_time_s]; the
  record must reach to_time_s (a run that stopped before fails the band).  Margin: tolerance -
  the largest deviation in the window (over the part recorded; NaN if nothing was).
* ``completed``: the run reached its stop time.  Margin: end time - stop time [s].
* ``max_duration``: the longest stretch in which the condition holds, measured from the first
  output time where it holds to the first where it no longer does (or the last recorded time),
  must be <= max_s.  Margin: max_s - that duration [s].

A case *passes* when every criterion does.  ``status`` is ``passed``, ``failed`` (a criterion
failed; the stop reason says why a run ended early) or ``error`` (an exception, not a Discard:
its message and traceback are in ``error``; the campaign goes on).

Results in ``DIR``:

* ``cases.jsonl``: one JSON row per finished case, appended (flushed, fsynced) as each case
  finishes; ``cases.csv``: the same rows sorted by case, rewritten after every case.  Columns:
  ``case_id``, ``status``, ``passed``, ``failed_criteria``, ``stop_reason``, ``completed``,
  ``end_time_s``, ``wall_time_s``, ``worker``, ``started_at``, ``finished_at``, ``kept``,
  ``error``; ``param.<component>.<parameter>`` (SI); ``pass.<criterion>``,
  ``margin.<criterion>_<unit>`` (SI, the variable's unit); ``metric.cmd_at_<t>s.<metric>``;
* ``histories/case_0007.npz``: the compact history of every case (percentile bands);
* ``cases/case_0007/``: the full run (scenario.toml, results.npz -- the CSV is left out, the
  .npz has the same rows --, metadata.json, case.json) of failing cases (``keep_failing``) and
  of the sample (``keep_sample``); ``hsv-cosim plot`` draws it;
* ``plan.json``, ``summary.json`` (counts, pass rates, throughput) and ``plots/``.

Resume: a second run with the same ``-o DIR`` reads ``cases.jsonl`` (a torn last line, from a
kill in the middle of a write, is ignored and the case rerun), skips the finished cases and
runs the others; it refuses, naming what changed, if the plan's fingerprint differs (the
scenario or the FMU sources changed) unless ``restart=True``, which deletes the campaign's
files in DIR (only those) first.  Ctrl-C: the parent stops submitting, the running cases stop
(they see the same SIGINT) and are not recorded, finished rows are kept, and the message says
how to resume.

Workers.  Local: a ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method
(pythonfmu FMUs load a Python interpreter's state into their process; never fork after FMUs
were loaded), ``max_cases_per_worker`` cases per process (a worker grows by about 0.5 MB a
case).  A worker process that dies (a crash inside an FMU) breaks the pool: the pool is
restarted and the cases that were running are retried; a case that was running at two such
breaks is recorded as an error.  Dask: ``distributed.Client(address)``, ``client.submit`` per
case; every worker must run one thread (``dask worker --nthreads 1``: two cases in one process
would share the embedded interpreter) and import this project (the same installation at the
same path, or the FMU folder on a filesystem the workers see: the FMUs are built once, by the
parent, into ``fmu_dir``; a worker that cannot see that folder builds its own copy).  Only the
parent writes results, so DIR need not be shared.
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import multiprocessing
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import time
import traceback
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from hsv_components import jsonio

from .campaign_schema import (NOISE_SEED_PARAMETER, SENSOR_FMU, BandCriterion, CampaignSpec,
                              CompletedCriterion, MaxDurationCriterion, campaign_fmu_problems)
from .scenario import Scenario, ScenarioError, load_scenario, si_parameter_name, unit_suffix

PLAN_FORMAT = 1
#: the files and folders of a campaign in its output folder (``restart`` deletes these only)
CAMPAIGN_FILES = ("plan.json", "cases.jsonl", "cases.csv", "summary.json")
CAMPAIGN_DIRS = ("histories", "cases", "plots")
#: the fixed leading columns of a case row
ROW_FIELDS = ("case_id", "status", "passed", "failed_criteria", "stop_reason", "completed", "end_time_s",
              "wall_time_s", "worker", "started_at", "finished_at", "kept", "error")
#: columns that differ between two runs of the same case (compare the rest)
VOLATILE_FIELDS = ("wall_time_s", "worker", "started_at", "finished_at")
_UNIFORM_BITS = 53


class CampaignError(ValueError):
    """A campaign cannot start or resume (the message says why and what to do)."""


class CaseInterrupted(Exception):
    """A case stopped by Ctrl-C in its worker: not a result, it is rerun on resume."""


# ---------------------------------------------------------------------------------------
# the plan
@dataclass(frozen=True)
class CasePlan:
    """One case: ``values`` maps ``component.<SI parameter>`` to its SI value (the
    dispersions, in file order), ``noise_seeds`` the sensors' ``noise_seed``; ``sample``: its
    full history is kept even if it passes."""

    case_id: int
    values: dict[str, float]
    noise_seeds: dict[str, int]
    sample: bool

    def to_json(self) -> dict:
        return {"case_id": self.case_id, "values": self.values, "noise_seeds": self.noise_seeds,
                "sample": self.sample}


@dataclass(frozen=True)
class Plan:
    cases: tuple[CasePlan, ...]
    fingerprint: str
    seed: int
    cases_in_file: int
    fmu_hashes: dict[str, str]
    scenario_model: dict

    def to_json(self, source: str, digest: str) -> dict:
        return {"format": PLAN_FORMAT, "scenario_file": source, "scenario_sha256": digest,
                "fingerprint": self.fingerprint, "seed": self.seed, "cases_in_file": self.cases_in_file,
                "cases": len(self.cases), "fmu_hashes": self.fmu_hashes, "scenario_model": self.scenario_model,
                "plan": [c.to_json() for c in self.cases]}


def _si_key(key: str, value: Any) -> str:
    """The SI name a component parameter key stands for (``init_altitude_ft`` -> ``init_altitude_m``)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return si_parameter_name(key)[0]
    return key


def _sensor_components(sc: Scenario) -> list[str]:
    return sorted(n for n, c in sc.components.items() if c.fmu == SENSOR_FMU)


def _samples(camp: CampaignSpec, n: int) -> np.ndarray:
    """(n, dispersions) samples in the unit of each dispersion's name (before ``apply``)."""
    from scipy.special import ndtr, ndtri
    rng = np.random.Generator(np.random.PCG64(camp.seed))
    k = rng.integers(0, 2 ** _UNIFORM_BITS, size=(n, len(camp.dispersions)), dtype=np.int64)
    u = (k.astype(np.float64) + 0.5) / 2.0 ** _UNIFORM_BITS  # in (0, 1): the inverse CDFs stay finite
    out = np.empty_like(u)
    for j, d in enumerate(camp.dispersions):
        if d.distribution == "normal":
            out[:, j] = d.mean + d.std * ndtri(u[:, j])
        elif d.distribution == "uniform":
            out[:, j] = d.low + (d.high - d.low) * u[:, j]
        else:  # truncated normal: the inverse CDF of the normal restricted to [low, high]
            a, b = ndtr((d.low - d.mean) / d.std), ndtr((d.high - d.mean) / d.std)
            x = d.mean + d.std * ndtri(a + u[:, j] * (b - a))
            if not (np.all(x >= d.low) and np.all(x <= d.high)):  # the tails of ndtri: never seen
                raise CampaignError(f"campaign.dispersions[{j}] ({d.parameter}): truncated normal sampling left "
                                    f"[{d.low}, {d.high}] (mean {d.mean}, std {d.std}: too far in the tail)")
            out[:, j] = x
    return out


def scenario_fingerprint_model(sc: Scenario) -> dict:
    """The validated scenario as JSON data without the settings that do not change a case."""
    d = sc.model_dump(mode="json", by_alias=True)
    if d.get("campaign"):
        d["campaign"].pop("cases", None)
        d["campaign"].pop("max_cases_per_worker", None)
    return d


def sample_plan(sc: Scenario, n_cases: int | None = None, fmu_hashes: dict[str, str] | None = None) -> Plan:
    """Every case of the campaign (the first ``n_cases``, default ``campaign.cases``).

    Raises
    ------
    CampaignError
        If the scenario has no ``[campaign]`` section or ``n_cases`` < 1.
    """
    camp = sc.campaign
    if camp is None:
        raise CampaignError(f"scenario {sc.scenario.name!r} has no [campaign] section")
    n = camp.cases if n_cases is None else int(n_cases)
    if n < 1:
        raise CampaignError(f"cases={n_cases}: allowed at least 1")
    x = _samples(camp, n)
    keep_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(camp.seed, spawn_key=(1,))))
    order = np.argsort(keep_rng.random(camp.cases), kind="stable")
    sample = set(int(i) for i in order[: camp.keep_sample])
    sensors = _sensor_components(sc) if camp.noise_seeds else []
    cases = []
    for i in range(n):
        values = {}
        for j, d in enumerate(camp.dispersions):
            comp, (si_name, factor) = d.component, d.si_parameter()
            if d.apply == "set":
                v = factor * x[i, j]
            else:
                base = float(sc.components[comp].si_parameters()[si_name])
                v = base + factor * x[i, j] if d.apply == "add" else base * x[i, j]
            values[f"{comp}.{si_name}"] = float(v)
        seeds = {f"{s}.{NOISE_SEED_PARAMETER}": int(np.random.SeedSequence(camp.seed, spawn_key=(2, i, k))
                                                   .generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)
                 for k, s in enumerate(sensors)}
        cases.append(CasePlan(i, values, seeds, i in sample))
    model = scenario_fingerprint_model(sc)
    hashes = dict(sorted((fmu_hashes or {}).items()))
    fp = hashlib.sha256(json.dumps({"scenario": model, "fmus": hashes}, sort_keys=True).encode()).hexdigest()
    return Plan(tuple(cases), fp, camp.seed, camp.cases, hashes, model)


# ---------------------------------------------------------------------------------------
# a case's scenario, and its file
def case_scenario(base: Scenario, case: CasePlan, extra_columns: Iterable[str] = ()) -> Scenario:
    """The base scenario with the case's values (SI keys, replacing any setting of the same
    parameter), without ``[campaign]``, with ``extra_columns`` added to a non-empty output
    selection."""
    d = base.model_dump(by_alias=True, exclude={"campaign"}, exclude_none=True)
    for ref, value in list(case.values.items()) + list(case.noise_seeds.items()):
        comp, si_name = ref.split(".", 1)
        params = d["components"][comp].setdefault("parameters", {})
        for k in [k for k, v in params.items() if _si_key(k, v) == si_name]:
            del params[k]
        params[si_name] = value
    outputs = d.setdefault("outputs", {})
    variables = list(outputs.get("variables") or [])
    for c in extra_columns:
        if c not in variables:
            variables.append(c)
    outputs["variables"] = variables
    d["scenario"]["description"] = (f"case {case.case_id} of the campaign of {base.scenario.name!r} (seed "
                                    f"{base.campaign.seed if base.campaign else '-'}); "
                                    + d["scenario"].get("description", ""))
    return Scenario.model_validate(d)


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string (\" \\ \n \uXXXX escapes) is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _toml_table(lines: list[str], path: list[str], d: dict, header: str | None) -> None:
    scalars = [k for k, v in d.items() if not isinstance(v, dict) and not _is_table_array(v)]
    if header is not None and (scalars or len(scalars) == len(d) or header.startswith("[[")):
        lines.append(header)  # (a table of tables only needs no header of its own)
    for k, v in d.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            p = path + [_toml_key(k)]
            lines.append("")
            _toml_table(lines, p, v, f"[{'.'.join(p)}]")
    for k, v in d.items():
        if _is_table_array(v):
            p = path + [_toml_key(k)]
            for item in v:
                lines.append("")
                _toml_table(lines, p, item, f"[[{'.'.join(p)}]]")


def document_to_toml(d: dict, comment: str) -> str:
    """A TOML document for a scenario's nested dict (tables, arrays of tables, scalars, arrays),
    headed by the line ``# comment``."""
    lines: list[str] = [f"# {comment}"]
    _toml_table(lines, [], d, None)
    return "\n".join(lines) + "\n"


def scenario_to_toml(sc: Scenario) -> str:
    """A scenario file for ``sc`` (every setting written out; loads back to an equal scenario)."""
    return document_to_toml(sc.model_dump(by_alias=True, exclude_none=True),
                            "a case of a robustness campaign, written by hsv-cosim campaign (orchestration/campaign.py)")


# ---------------------------------------------------------------------------------------
# criteria, metrics, compact history
@dataclass(frozen=True)
class CriterionOutcome:
    name: str
    passed: bool
    margin: float
    margin_unit: str  # the SI suffix of the margin's column ('' dimensionless, '_s' ...)
    detail: str


def _column(cols: dict[str, np.ndarray], name: str, n: int) -> np.ndarray:
    v = cols.get(name)
    if v is None:
        if n == 0:
            return np.zeros(0)
        raise ValueError(f"the criterion's variable {name!r} was not recorded (recorded: {sorted(cols)[:8]}...)")
    return np.asarray(v, dtype=float)


def evaluate_criteria(camp: CampaignSpec, t: np.ndarray, cols: dict[str, np.ndarray], completed: bool,
                      end_time_s: float, start_time_s: float, stop_time_s: float) -> list[CriterionOutcome]:
    """The campaign's criteria on one run's recorded outputs (see the module docstring)."""
    eps = 1e-9
    t = np.asarray(t, dtype=float)
    n = t.size
    last = float(t[-1]) if n else start_time_s
    out = []
    for c in camp.criteria:
        if isinstance(c, CompletedCriterion):
            out.append(CriterionOutcome(c.name, bool(completed), end_time_s - stop_time_s, "_s",
                                        "" if completed else f"the run ended at t={end_time_s:.6g} s"))
        elif isinstance(c, BandCriterion):
            y = _column(cols, c.variable, n)
            target = _column(cols, c.reference, n) if c.reference else np.full(n, c.target_si())
            hi = c.to_time_s if c.to_time_s is not None else stop_time_s
            sel = (t >= c.from_time_s - eps) & (t <= hi + eps)
            tol = c.tolerance_si()
            suffix = unit_suffix(c.variable)
            if not np.any(sel):
                out.append(CriterionOutcome(c.name, False, math.nan, suffix,
                                            f"no output in [{c.from_time_s:g}, {hi:g}] s (the run ended at "
                                            f"t={last:.6g} s)"))
                continue
            dev = np.abs(y[sel] - target[sel])
            k = int(np.nanargmax(dev)) if np.any(np.isfinite(dev)) else 0
            peak = float(dev[k]) if np.all(np.isfinite(dev)) else math.inf
            covered = last >= hi - eps
            ok = covered and peak <= tol
            detail = ""
            if not covered:
                detail = f"the run ended at t={last:.6g} s, before the window's end {hi:g} s"
            elif not ok:
                detail = (f"|{c.variable} - {c.reference or repr(c.target_si())}| = {peak:.6g} > {tol:.6g} "
                          f"at t={float(t[sel][k]):.6g} s")
            out.append(CriterionOutcome(c.name, bool(ok), tol - peak, suffix, detail))
        elif isinstance(c, MaxDurationCriterion):
            y = _column(cols, c.variable, n)
            if c.op == "true":
                cond = y > 0.5
            elif c.op == "false":
                cond = ~(y > 0.5)
            else:
                v = c.value_si()
                cond = {">=": y >= v, "<=": y <= v, ">": y > v, "<": y < v}[c.op]
            longest, at = 0.0, math.nan
            i = 0
            while i < n:
                if cond[i]:
                    j = i
                    while j + 1 < n and cond[j + 1]:
                        j += 1
                    dur = float(t[j + 1] - t[i]) if j + 1 < n else float(t[j] - t[i])
                    if math.isnan(at) or dur > longest:
                        longest, at = dur, float(t[i])
                    i = j + 1
                else:
                    i += 1
            ok = longest <= c.max_s
            out.append(CriterionOutcome(c.name, bool(ok), c.max_s - longest, "_s",
                                        "" if ok else f"{c.variable} {c.op} {c.value if c.value is not None else ''}"
                                        f" for {longest:.6g} s > {c.max_s:g} s from t={at:.6g} s"))
    return out


def run_metrics(cols: dict[str, np.ndarray], metadata: dict, completed: bool, stop_reason: str,
                stop_time_s: float) -> dict[str, float]:
    """Tracking metrics per command (:func:`hsv_components.reference.tracking_metrics` on the
    run's columns); empty if the scenario has no vehicle loop with M and alpha references."""
    from types import SimpleNamespace

    from hsv_components.analysis.reference import tracking_metrics
    from .plots import run_series
    if "time_s" not in cols or np.asarray(cols["time_s"]).size == 0:
        return {}
    rs = run_series(cols, metadata)
    if rs.mach_ref is None or rs.alpha_ref_rad is None or np.all(np.isnan(rs.mach)):
        return {}
    commands = []
    for tc in rs.command_times_s:
        k = int(np.searchsorted(rs.t, tc - 1e-9))
        if k < rs.t.size:
            commands.append(SimpleNamespace(time_s=tc, mach=float(rs.mach_ref[k]), gamma_rad=float(rs.gamma_ref[k])))
    res = SimpleNamespace(t=rs.t, z=rs.z, mach=rs.mach, gamma_rad=rs.gamma_rad, alpha_ref_rad=rs.alpha_ref_rad,
                          case=SimpleNamespace(commands=commands, stop_time_s=stop_time_s),
                          stop_reason=stop_reason, completed=completed)
    flat = {}
    for ph in tracking_metrics(res)["phases"]:
        tag = f"cmd_at_{ph['command_time_s']:g}s"
        for k, v in ph.items():
            if k not in ("command_time_s", "mach_ref") and isinstance(v, (int, float)):
                flat[f"metric.{tag}.{k}"] = float(v)
    return flat


def history_grid(start_time_s: float, stop_time_s: float, interval_s: float) -> np.ndarray:
    n = int(math.floor((stop_time_s - start_time_s) / interval_s + 1e-9))
    return start_time_s + interval_s * np.arange(n + 1)


def compact_history(t: np.ndarray, cols: dict[str, np.ndarray], names: Iterable[str], start_time_s: float,
                    stop_time_s: float, interval_s: float) -> dict[str, np.ndarray]:
    """``names`` interpolated onto the campaign's history grid (NaN past the record's end)."""
    grid = history_grid(start_time_s, stop_time_s, interval_s)
    t = np.asarray(t, dtype=float)
    out = {"time_s": grid}
    inside = grid <= (t[-1] + 1e-9 if t.size else -np.inf)
    for name in names:
        y = np.full(grid.size, np.nan)
        if t.size and name in cols:
            y[inside] = np.interp(grid[inside], t, np.asarray(cols[name], dtype=float))
        out[name] = y
    return out


# ---------------------------------------------------------------------------------------
# one case in a worker
@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs for one case (picklable; no open files, no FMU)."""

    case: CasePlan
    base: Scenario
    source: str
    fmu_dir: str | None
    extra_columns: tuple[str, ...]
    history_columns: tuple[str, ...]


_IN_CASE = False
#: a local worker saw Ctrl-C: the running case stops, and the worker starts no other
_INTERRUPTED = False


def _on_sigint(signum, frame):  # installed in local workers (the parent sees the same Ctrl-C)
    global _INTERRUPTED
    _INTERRUPTED = True
    if _IN_CASE:
        raise KeyboardInterrupt


def _worker_init() -> None:
    signal.signal(signal.SIGINT, _on_sigint)


def _read_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _now() -> str:
    from datetime import datetime
    return datetime.now().isoformat(timespec="milliseconds")


def _base_row(case: CasePlan) -> dict:
    row: dict[str, Any] = {"case_id": case.case_id, "status": "error", "passed": False, "failed_criteria": "",
                           "stop_reason": "", "completed": False, "end_time_s": math.nan, "wall_time_s": math.nan,
                           "worker": f"{socket.gethostname()}:{os.getpid()}", "started_at": _now(),
                           "finished_at": "", "kept": False, "error": ""}
    row.update({f"param.{k}": v for k, v in case.values.items()})
    row.update({f"param.{k}": v for k, v in case.noise_seeds.items()})
    return row


def run_case(task: CaseTask) -> dict:
    """Run one case; returns ``{"row": ..., "history": {...}, "files": {...} or None}``.

    Never raises for a failing or erroring case (the error is in the row); raises
    :class:`CaseInterrupted` only when Ctrl-C stopped it.
    """
    global _IN_CASE
    case, sc_base = task.case, task.base
    if _INTERRUPTED:
        raise CaseInterrupted(f"case {case.case_id}: not started, the worker saw Ctrl-C")
    camp = sc_base.campaign
    t_wall = time.perf_counter()
    row = _base_row(case)
    history: dict[str, np.ndarray] = {}
    tmp = Path(tempfile.mkdtemp(prefix=f"hsv_case_{case.case_id:04d}_"))
    t0, t1 = sc_base.scenario.start_time_s, sc_base.scenario.stop_time_s
    try:
        _IN_CASE = True
        from .master import RunStopped
        from .results import load_results
        from .run import run_scenario
        sc = case_scenario(sc_base, case, task.extra_columns)
        (tmp / "scenario.toml").write_text(scenario_to_toml(sc))
        fmu_dir = Path(task.fmu_dir) if task.fmu_dir and Path(task.fmu_dir).is_dir() else None
        try:
            res = run_scenario(tmp / "scenario.toml", tmp, fmu_dir=fmu_dir, progress=False)
            completed, stop_reason = res.completed, res.stop_reason
            end_time_s = float(res.metadata.get("end_time_s", math.nan))
        except RunStopped as exc:  # e.g. initialization failed (an untrimmable dispersed model)
            completed, stop_reason, end_time_s = False, exc.reason, t0
        if _INTERRUPTED:
            raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C")
        try:
            cols, meta = load_results(tmp)
        except (OSError, ValueError, KeyError):
            cols, meta = {"time_s": np.zeros(0)}, {}
        meta.setdefault("scenario", {}).setdefault("content", (tmp / "scenario.toml").read_text())
        t = np.asarray(cols.get("time_s", np.zeros(0)), dtype=float)
        outcomes = evaluate_criteria(camp, t, cols, completed, end_time_s, t0, t1)
        metrics = run_metrics(cols, meta, completed, stop_reason, t1)
        history = compact_history(t, cols, task.history_columns, t0, t1, camp.history_interval_s)
        passed = all(o.passed for o in outcomes)
        row.update({"status": "passed" if passed else "failed", "passed": passed,
                    "failed_criteria": ";".join(o.name for o in outcomes if not o.passed),
                    "stop_reason": stop_reason, "completed": bool(completed), "end_time_s": end_time_s})
        for o in outcomes:
            row[f"pass.{o.name}"] = o.passed
            row[f"margin.{o.name}{o.margin_unit}"] = o.margin
        details = "; ".join(f"{o.name}: {o.detail}" for o in outcomes if o.detail)
        if details:
            row["criteria_detail"] = details
        row.update(metrics)
    except (KeyboardInterrupt, CaseInterrupted):
        shutil.rmtree(tmp, ignore_errors=True)
        raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C") from None
    except Exception as exc:  # a real error: a row, not a dead campaign
        if _INTERRUPTED:  # a KeyboardInterrupt inside an FMU comes back as an FMU error
            shutil.rmtree(tmp, ignore_errors=True)
            raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C ({type(exc).__name__})") from None
        tb = traceback.format_exc(limit=8)
        row.update({"status": "error", "passed": False, "error": f"{type(exc).__name__}: {exc}\n{tb}"[-4000:]})
    finally:
        _IN_CASE = False
    row["wall_time_s"] = time.perf_counter() - t_wall
    row["finished_at"] = _now()
    keep = (camp.keep_failing and not row["passed"]) or (row["passed"] and case.sample)
    row["kept"] = bool(keep)
    files = _read_files(tmp) if keep else None
    base = sc_base.outputs.file
    if files and f"{base}.npz" in files:
        files.pop(f"{base}.csv", None)  # the same rows as the .npz (a 2200-s case: 6 MB of text)
    shutil.rmtree(tmp, ignore_errors=True)
    return {"row": row, "history": history, "files": files}


def _error_outcome(case: CasePlan, message: str) -> dict:
    row = _base_row(case)
    row.update({"status": "error", "error": message, "finished_at": _now(), "worker": "", "started_at": ""})
    return {"row": row, "history": {}, "files": None}


# ---------------------------------------------------------------------------------------
# the campaign folder
def case_name(case_id: int) -> str:
    return f"case_{case_id:04d}"


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON: {type(v).__name__}")


def _json_row(row: dict) -> str:
    # strict JSON: a non-finite value is null (read back as NaN, _row_from_json)
    return jsonio.dumps(row, default=_jsonable)


def _row_from_json(row: dict) -> dict:
    """A row of cases.jsonl as written: null (a non-finite number) back to NaN."""
    return {k: (math.nan if v is None else v) for k, v in row.items()}


class CampaignStore:
    """The campaign's files in its output folder; the parent process is the only writer."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)

    def clear(self) -> None:
        for name in CAMPAIGN_FILES:
            (self.dir / name).unlink(missing_ok=True)
        for name in CAMPAIGN_DIRS:
            shutil.rmtree(self.dir / name, ignore_errors=True)

    def read_plan(self) -> dict | None:
        p = self.dir / "plan.json"
        if not p.is_file():
            return None
        try:
            return json.loads(p.read_text())
        except ValueError as exc:
            raise CampaignError(f"{p}: not a readable plan ({exc}); use --restart to start over") from None

    def write_plan(self, plan: Plan, source: str, digest: str) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / "plan.json.partial"
        tmp.write_text(json.dumps(plan.to_json(source, digest), indent=1))
        tmp.replace(self.dir / "plan.json")

    def read_rows(self) -> tuple[dict[int, dict], int]:
        """(finished rows by case id, number of unreadable lines ignored)."""
        p = self.dir / "cases.jsonl"
        rows: dict[int, dict] = {}
        bad = 0
        if not p.is_file():
            return rows, bad
        for line in p.read_text().splitlines():
            if not line.strip():
                continue
            try:
                r = _row_from_json(json.loads(line))
                rows[int(r["case_id"])] = r
            except (ValueError, KeyError, TypeError):
                bad += 1  # a line torn by a kill during its write: that case is rerun
        return rows, bad

    def record(self, outcome: dict) -> dict:
        """Write a finished case: its compact history, its kept files, then its row."""
        row = outcome["row"]
        name = case_name(int(row["case_id"]))
        hist = outcome.get("history") or {}
        if hist:
            d = self.dir / "histories"
            d.mkdir(parents=True, exist_ok=True)
            tmp = d / f"{name}.partial.npz"
            np.savez_compressed(tmp, **hist)
            tmp.replace(d / f"{name}.npz")
        files = outcome.get("files")
        if files is not None:
            d = self.dir / "cases" / name
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir(parents=True)
            for fname, data in files.items():
                (d / fname).write_bytes(data)
            (d / "case.json").write_text(jsonio.dumps(row, indent=1, default=_jsonable))
        with open(self.dir / "cases.jsonl", "a") as f:
            f.write(_json_row(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        return row

    def write_csv(self, rows: dict[int, dict]) -> Path:
        cols = table_columns(rows.values())
        p = self.dir / "cases.csv"
        tmp = self.dir / "cases.csv.partial"
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for cid in sorted(rows):
                r = rows[cid]
                w.writerow([_csv_cell(r.get(c, "")) for c in cols])
        tmp.replace(p)
        return p


def _csv_cell(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return v.replace("\n", " | ")
    return str(v)


def table_columns(rows: Iterable[dict]) -> list[str]:
    """Fixed fields, then ``param.*``, ``pass.*``, ``margin.*``, ``metric.*``, then the rest."""
    keys: set[str] = set()
    for r in rows:
        keys.update(r)
    fixed = [k for k in ROW_FIELDS if k in keys] if keys else list(ROW_FIELDS)
    groups = []
    for prefix in ("param.", "pass.", "margin.", "metric."):
        groups += sorted(k for k in keys if k.startswith(prefix))
    rest = sorted(keys - set(fixed) - set(groups))
    return fixed + groups + rest


def load_cases(out_dir: str | Path) -> list[dict]:
    """The finished rows of a campaign folder, sorted by case."""
    rows, _ = CampaignStore(out_dir).read_rows()
    return [rows[k] for k in sorted(rows)]


# ---------------------------------------------------------------------------------------
# executors
class _Progress:
    def __init__(self, total: int, already: int, enabled: bool):
        from .progress import ProgressBar
        self.total, self.already = total, already
        self.n = already
        self.passed = 0
        self.failed = 0
        self.errors = 0
        self.t0 = time.perf_counter()
        self.bar = ProgressBar(total, start=already, unit="cases", enabled=enabled) if total > already else None

    def count(self, row: dict) -> None:
        self.n += 1
        if row["status"] == "passed":
            self.passed += 1
        elif row["status"] == "failed":
            self.failed += 1
        else:
            self.errors += 1

    def rate_per_min(self) -> float:
        el = time.perf_counter() - self.t0
        return (self.n - self.already) / el * 60.0 if el > 0 else 0.0

    def show(self, running: int, force: bool = False) -> None:
        if self.bar is None:
            return
        done_here = self.passed + self.failed + self.errors
        rate = 100.0 * self.passed / done_here if done_here else float("nan")
        self.bar.update(self.n, f"{running} in flight  pass {rate:.1f}%  {self.failed} failed  {self.errors} errors  "
                                f"{self.rate_per_min():.2f} cases/min", force=force)

    def close(self, message: str = "") -> None:
        if self.bar is not None:
            self.bar.close(message)
        elif message:
            print(message, file=sys.stderr)


def _run_local(tasks: list[CaseTask], workers: int, max_cases_per_worker: int,
               handle: Callable[[dict], None], progress: _Progress) -> bool:
    """Run ``tasks`` in a spawn process pool; True if interrupted (Ctrl-C)."""
    ctx = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    strikes: Counter[int] = Counter()
    interrupted = False
    while pending and not interrupted:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                 max_tasks_per_child=max_cases_per_worker)
        inflight: dict = {}
        abandon = False
        try:
            broken = False
            while (pending and not broken and not interrupted) or inflight:
                while pending and not broken and not interrupted and len(inflight) < workers + 1:
                    t = pending.popleft()
                    inflight[ex.submit(run_case, t)] = t
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                for f in done:
                    t = inflight.pop(f)
                    if f.cancelled():
                        continue
                    exc = f.exception()
                    if exc is None:
                        handle(f.result())
                    elif isinstance(exc, BrokenProcessPool):
                        broken = True
                        strikes[t.case.case_id] += 1
                        if strikes[t.case.case_id] >= 2:
                            handle(_error_outcome(t.case, "the worker process died twice while running this case "
                                                          f"({exc}); a crash inside an FMU?"))
                        else:
                            pending.appendleft(t)
                    elif isinstance(exc, CaseInterrupted):
                        interrupted = True  # a worker saw Ctrl-C (the parent may not): stop the campaign
                        for g in inflight:
                            g.cancel()  # the cases not started yet
                    else:
                        handle(_error_outcome(t.case, f"{type(exc).__name__}: {exc}"))
                progress.show(len(inflight))
        except KeyboardInterrupt:
            interrupted = True
            for f in inflight:
                f.cancel()
            running = [f for f in inflight if not f.cancelled()]
            if running:
                print(f"\ninterrupted: stopping the {len(running)} case(s) in flight (Ctrl-C again to abandon them)",
                      file=sys.stderr, flush=True)
            try:
                for f in running:
                    try:
                        outcome = f.result()
                    except (CaseInterrupted, BrokenProcessPool):
                        continue
                    except Exception:
                        continue
                    handle(outcome)  # it finished before the interrupt reached it: a valid result
            except KeyboardInterrupt:
                abandon = True
        finally:
            ex.shutdown(wait=not abandon, cancel_futures=True)
    return interrupted


def _run_dask(tasks: list[CaseTask], address: str, handle: Callable[[dict], None], progress: _Progress) -> bool:
    """Run ``tasks`` on a Dask distributed cluster; True if interrupted (Ctrl-C)."""
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise CampaignError(f"--scheduler needs dask[distributed] ({exc})") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None
    futures: dict = {}
    try:
        threads = client.nthreads()
        if not threads:
            raise CampaignError(f"--scheduler {address}: the cluster has no worker")
        many = {w: n for w, n in threads.items() if n != 1}
        if many:
            raise CampaignError(f"--scheduler {address}: workers {many} run more than one thread; each must run one "
                                "(dask worker --nthreads 1): pythonfmu FMUs share one interpreter per process")
        import uuid
        tag = uuid.uuid4().hex[:8]
        for t in tasks:
            futures[client.submit(run_case, t, pure=False, key=f"hsv-case-{tag}-{t.case.case_id:05d}")] = t
        for f in as_completed(list(futures)):
            t = futures.pop(f)
            try:
                outcome = f.result()
            except CaseInterrupted:
                continue
            except Exception as exc:  # KilledWorker (a crash inside an FMU?), a lost connection ...
                outcome = _error_outcome(t.case, f"{type(exc).__name__}: {exc}")
            handle(outcome)
            progress.show(len(futures))
        return False
    except KeyboardInterrupt:
        client.cancel(list(futures))
        return True
    finally:
        client.close()


# ---------------------------------------------------------------------------------------
# the composition
class _sigint_deferred:
    """Hold a SIGINT (Ctrl-C) that arrives inside the block and raise it at the block's end
    (main thread only; elsewhere a no-op)."""

    def __enter__(self):
        import threading
        self.active = threading.current_thread() is threading.main_thread()
        self.seen = False
        if self.active:
            self.previous = signal.signal(signal.SIGINT, self._hold)
        return self

    def _hold(self, signum, frame):
        self.seen = True

    def __exit__(self, *exc):
        if self.active:
            signal.signal(signal.SIGINT, self.previous)
            if self.seen and exc[0] is None and self.previous not in (signal.SIG_IGN, None):
                raise KeyboardInterrupt
        return False


@dataclass
class CampaignResult:
    out_dir: Path
    total: int
    done: int
    passed: int
    failed: int
    errors: int
    interrupted: bool
    ran_now: int
    wall_time_s: float
    cases_per_min: float
    summary: dict = field(default_factory=dict)


def _fmu_tables(sc: Scenario, fmu_dir: Path | None) -> tuple[dict, dict, dict[str, str], Path | None]:
    """Build the FMUs (parent, once); their variable tables, ranges and source hashes."""
    from fmpy import read_model_description

    from .run import _fmu_paths
    from .scenario import variable_table
    paths = _fmu_paths(sc, fmu_dir)
    variables, ranges, hashes = {}, {}, {}
    for name, comp in sc.components.items():
        path = Path(paths.get(comp.fmu) or comp.fmu)
        if not path.is_file():
            raise ScenarioError("campaign", [f"components.{name}.fmu={comp.fmu!r}: no such file"])
        md = read_model_description(str(path))
        variables[name] = variable_table(md)  # (causality, type, variability, feedthrough)
        ranges[name] = {v.name: (float(v.min) if v.min is not None else None,
                                 float(v.max) if v.max is not None else None)
                        for v in md.modelVariables if v.type == "Real"}
        if comp.fmu not in hashes:
            cache = path.with_name(path.name + ".build.json")
            try:
                hashes[comp.fmu] = json.loads(cache.read_text())["source_hash"]
            except (OSError, ValueError, KeyError):
                hashes[comp.fmu] = hashlib.sha256(path.read_bytes()).hexdigest()
    fdir = next(iter(paths.values())).parent if paths else fmu_dir
    return variables, ranges, hashes, fdir


def _needed_columns(sc: Scenario, variables: dict) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(columns to add to the output selection, compact history columns).

    An empty output selection (every output) is spelled out, so that adding the inputs a
    criterion needs (a command such as ``controller.mach_ref``) keeps every output."""
    camp = sc.campaign
    kinds = {n: c.fmu for n, c in sc.components.items()}

    def first(*ks):
        return next((n for n, k in kinds.items() if k in ks), None)

    plant, act, ctrl = first("plant", "cdm_plant"), first("actuator"), first("imc_controller", "lqr_controller")
    loop = []
    if plant:
        loop += [f"{plant}.mach", f"{plant}.flight_path_angle_rad", f"{plant}.alpha_rad"]
    if act:
        loop += [f"{act}.elevator_rad", f"{act}.fuel_air_ratio"]
    history = list(camp.history_variables) or loop
    if not history:
        history = [v for c in camp.criteria for v in c.variables()]
    metric_cols = list(loop) + ([f"{ctrl}.alpha_ref_rad"] if ctrl else [])
    want = []
    if not sc.outputs.variables:
        want = [f"{n}.{v}" for n, table in variables.items() for v, info in table.items()
                if info[0] == "output" and info[1] in ("Real", "Integer", "Boolean")]
    for v in [v for c in camp.criteria for v in c.variables()] + history + metric_cols:
        inst, var = v.split(".", 1)
        if var in variables.get(inst, {}) and v not in want:
            want.append(v)
    history = [v for v in history if v.split(".", 1)[1] in variables.get(v.split(".", 1)[0], {})]
    return tuple(want), tuple(dict.fromkeys(history))


def prepare(path: str | Path, n_cases: int | None = None, fmu_dir: Path | None = None):
    """Load and check the campaign (schema, components, FMUs), build the FMUs, make the plan.

    Returns
    -------
    (Scenario, sha256 of the file, Plan, fmu folder, extra output columns, history columns)

    Raises
    ------
    ScenarioError
        Every problem of the scenario and its campaign, against the FMUs too.
    CampaignError
        No ``[campaign]`` section, or a case scenario that does not round-trip.
    """
    from .scenario import check_against_fmus
    sc, digest = load_scenario(path)
    if sc.campaign is None:
        raise CampaignError(f"{path}: no [campaign] section (see orchestration/campaign_schema.py)")
    variables, ranges, hashes, fdir = _fmu_tables(sc, fmu_dir)
    probs = campaign_fmu_problems(sc, variables, ranges)
    if probs:
        raise ScenarioError(str(path), probs)
    plan = sample_plan(sc, n_cases, hashes)
    extra, hist = _needed_columns(sc, variables)
    first = case_scenario(sc, plan.cases[0], extra)
    check_against_fmus(first, variables, f"{path} (case 0 of the campaign)")
    import tomllib
    back = Scenario.model_validate(tomllib.loads(scenario_to_toml(first)))
    if back != first:
        raise CampaignError(f"{path}: the case scenario does not survive writing and reading back (a bug)")
    return sc, digest, plan, fdir, extra, hist


def _plan_difference(stored: dict, plan: Plan) -> str:
    out = []
    a, b = stored.get("scenario_model") or {}, plan.scenario_model
    for k in sorted(set(a) | set(b)):
        if a.get(k) != b.get(k):
            out.append(f"[{k}]" if k != "campaign" else "[campaign] (other than cases)")
    fa, fb = stored.get("fmu_hashes") or {}, plan.fmu_hashes
    for k in sorted(set(fa) | set(fb)):
        if fa.get(k) != fb.get(k):
            out.append(f"the sources of the {k!r} FMU")
    return ", ".join(out) or "the plan format"


def summarize(rows: list[dict], total: int) -> dict:
    """Counts, the pass rate and each criterion's pass rate of the finished rows."""
    n = len(rows)
    by = Counter(r["status"] for r in rows)
    crit: dict[str, dict] = {}
    for r in rows:
        for k, v in r.items():
            if k.startswith("pass."):
                c = crit.setdefault(k[5:], {"passed": 0, "evaluated": 0})
                c["evaluated"] += 1
                c["passed"] += int(bool(v))
    for c in crit.values():
        c["pass_rate"] = c["passed"] / c["evaluated"] if c["evaluated"] else math.nan
    return {"cases_total": total, "cases_done": n, "passed": by.get("passed", 0), "failed": by.get("failed", 0),
            "errors": by.get("error", 0), "pass_rate": by.get("passed", 0) / n if n else math.nan,
            "criteria": crit,
            "failed_cases": [r["case_id"] for r in rows if r["status"] == "failed"],
            "error_cases": [r["case_id"] for r in rows if r["status"] == "error"]}


def run_campaign(path: str | Path, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
                 cases: int | None = None, restart: bool = False, fmu_dir: Path | None = None,
                 progress: bool = True, plots: bool = True, max_new_cases: int | None = None) -> CampaignResult:
    """Run (or resume) the campaign of a scenario file; see the module docstring.

    Parameters
    ----------
    path : the scenario file with a ``[campaign]`` section.
    out_dir : the campaign folder (created; resumed if it holds the same campaign).
    workers : local worker processes (default: the CPU count, at most the cases to run).
    scheduler : a Dask scheduler address (``tcp://host:8786``): run there instead.
    cases : run the first ``cases`` cases of the plan instead of ``campaign.cases``.
    restart : delete the campaign's files in ``out_dir`` and start over.
    fmu_dir : where the FMUs are built and cached.
    plots : write the plots when every case is done.
    max_new_cases : stop after this many new cases (as an interruption; for tests and trials).

    Raises
    ------
    ScenarioError, CampaignError
        A bad scenario or campaign, or a folder holding another campaign (without ``restart``).
    """
    t_wall = time.perf_counter()
    if workers is not None and workers < 1:
        raise CampaignError(f"workers={workers}: allowed at least 1")
    sc, digest, plan, fdir, extra, hist = prepare(path, cases, fmu_dir)
    store = CampaignStore(out_dir)
    if restart:
        store.clear()
    stored = store.read_plan()
    if stored is not None and stored.get("fingerprint") != plan.fingerprint:
        raise CampaignError(f"{out_dir}: holds a campaign of another plan (changed since it started: "
                            f"{_plan_difference(stored, plan)}); use --restart to delete its results and start "
                            "over, or another output folder")
    rows, torn = store.read_rows()
    if stored is None and rows:
        raise CampaignError(f"{out_dir}: has cases.jsonl but no plan.json; use --restart to start over")
    planned = {c.case_id: c for c in plan.cases}
    for cid, r in rows.items():
        c = planned.get(cid)
        if c is not None and any(r.get(f"param.{k}") != v for k, v in {**c.values, **c.noise_seeds}.items()):
            raise CampaignError(f"{out_dir}/cases.jsonl: case {cid}'s parameters differ from the plan's; "
                                "use --restart to start over")
    store.write_plan(plan, str(path), digest)
    if torn:
        print(f"{out_dir}/cases.jsonl: {torn} unreadable line(s) ignored (a write cut by a kill); those cases "
              "run again", file=sys.stderr)
    todo = [c for c in plan.cases if c.case_id not in rows]
    if max_new_cases is not None:
        todo = todo[: max(0, int(max_new_cases))]
    tasks = [CaseTask(c, sc, str(path), str(fdir) if fdir else None, extra, hist) for c in todo]
    n_total = len(plan.cases)
    done_before = sum(1 for cid in rows if cid in planned)
    prog = _Progress(n_total, done_before, progress)
    n_workers = max(1, int(workers or min(os.cpu_count() or 1, max(1, len(tasks)))))
    if progress:
        where = f"Dask scheduler {scheduler}" if scheduler else f"{n_workers} local worker(s)"
        print(f"campaign {sc.scenario.name}: {n_total} cases ({done_before} done before), {len(tasks)} to run on "
              f"{where}; results in {out_dir}", file=sys.stderr, flush=True)

    def handle(outcome: dict) -> None:
        with _sigint_deferred():  # a Ctrl-C never tears a row: it is raised after the writes
            row = store.record(outcome)
            rows[int(row["case_id"])] = row
            store.write_csv({k: v for k, v in rows.items() if k in planned})
        prog.count(row)

    interrupted = False
    if tasks:
        if scheduler:
            interrupted = _run_dask(tasks, scheduler, handle, prog)
        else:
            interrupted = _run_local(tasks, n_workers, sc.campaign.max_cases_per_worker, handle, prog)
    ran_now = prog.n - done_before
    mine = [rows[k] for k in sorted(rows) if k in planned]
    store.write_csv({r["case_id"]: r for r in mine})
    wall = time.perf_counter() - t_wall
    summary = summarize(mine, n_total)
    summary.update({"scenario": str(path), "scenario_sha256": digest, "fingerprint": plan.fingerprint,
                    "seed": plan.seed, "scheduler": scheduler, "workers": None if scheduler else n_workers,
                    "ran_now": ran_now,
                    "wall_time_s_now": wall, "cases_per_min_now": prog.rate_per_min()})
    (store.dir / "summary.json").write_text(jsonio.dumps(summary, indent=1, default=_jsonable))
    stopped = interrupted or (max_new_cases is not None and len(mine) < n_total)
    if stopped:
        prog.close(f"campaign interrupted: {len(mine)} of {n_total} cases finished and kept in {out_dir}/cases.jsonl; "
                   f"resume with the same command (hsv-cosim campaign {path} -o {out_dir})")
    else:
        prog.close()
        if plots and mine:
            from .campaign_plots import plot_campaign
            plot_campaign(store.dir)
    return CampaignResult(store.dir, n_total, len(mine), summary["passed"], summary["failed"], summary["errors"],
                          stopped, ran_now, wall, prog.rate_per_min(), summary)
