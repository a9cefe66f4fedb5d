"""Robustness campaigns: one scenario, many cases with dispersed parameters, run in parallel.

``hsv-cosim campaign SCENARIO -o DIR [--workers N] [--scheduler ADDRESS] [--cases N] [--restart]``
runs :func:`run_campaign`.  The scenario's ``[campaign]`` section
(:mod:`orchestration.campaign_schema`) names the dispersed parameters and their distributions,
the number of cases, the seed and the pass/fail criteria.

The campaign is split by job: the plan (:mod:`orchestration.campaign_plan`), the criteria and
metrics of a case (:mod:`orchestration.campaign_criteria`), the executors (one case in a worker,
the local process pool, Dask: :mod:`orchestration.campaign_executor`) and the campaign folder
(:mod:`orchestration.campaign_store`); this module composes them (:func:`run_campaign`).  The
FMUs are built, read and checked by the run's composition root
(:mod:`orchestration.composition`), and every case runs through
:func:`orchestration.run.run_scenario`.

Plan.  Every case is drawn up front, reproducibly from the seed alone, and the plan goes to
``DIR/plan.json`` with its fingerprint (:mod:`orchestration.campaign_plan` says how).

A case is the base scenario with the case's values set on its components (a value replaces
the scenario's own setting of the same parameter; ``_ft``/``_deg`` keys are taken by their SI
name), written out as a complete scenario file (``scenario.toml``, runnable alone with
``hsv-cosim run``) and run by :func:`orchestration.run.run_scenario` in a worker process, in a
temporary folder.  The variables the criteria, the metrics and the compact history need are
added to the scenario's output selection.  The worker evaluates the criteria on the recorded
output grid, computes the tracking metrics (:func:`hsv_components.analysis.reference.tracking_metrics`:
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

import math
import os
import sys
import time
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from hsv_components import jsonio

from .campaign_criteria import CriterionOutcome, compact_history, evaluate_criteria, history_grid, run_metrics
from .campaign_executor import (CaseInterrupted, CaseTask, CampaignProgress, run_case, run_dask, run_local,
                                sigint_deferred)
from .campaign_plan import PLAN_FORMAT, CampaignError, CasePlan, Plan, case_scenario, fmu_hash, sample_plan, \
    scenario_fingerprint_model
from .campaign_plots import plot_campaign
from .campaign_schema import campaign_fmu_problems
from .campaign_store import (CAMPAIGN_DIRS, CAMPAIGN_FILES, ROW_FIELDS, VOLATILE_FIELDS, CampaignStore, case_name,
                             json_row, jsonable, load_cases, table_columns)
from .composition import component_fmus, fmu_paths
from .scenario import Scenario, ScenarioError, check_against_fmus, load_scenario, variable_table
from .scenario_toml import document_to_toml, scenario_to_toml

#: the names of the campaign's parts, importable from here as before the split
__all__ = ["CAMPAIGN_DIRS", "CAMPAIGN_FILES", "PLAN_FORMAT", "ROW_FIELDS", "VOLATILE_FIELDS", "CampaignError",
           "CampaignResult", "CampaignStore", "CasePlan", "CaseInterrupted", "CaseTask", "CriterionOutcome", "Plan",
           "case_name", "case_scenario", "compact_history", "document_to_toml", "evaluate_criteria", "history_grid",
           "json_row", "load_cases", "prepare", "run_campaign", "run_case", "run_metrics", "sample_plan",
           "scenario_fingerprint_model", "scenario_to_toml", "summarize", "table_columns"]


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


def _fmu_tables(sc: Scenario, source: str, fmu_dir: Path | None) -> tuple[dict, dict, dict[str, str], Path | None]:
    """Build the FMUs (parent, once; :func:`orchestration.composition.component_fmus`, as a run
    does); their variable tables, ranges and source hashes."""
    paths = fmu_paths(sc, fmu_dir)
    fmus = component_fmus(sc, source, fmu_dir)
    variables, ranges, hashes = {}, {}, {}
    for name, comp in sc.components.items():
        path, md = fmus[name]
        variables[name] = variable_table(md)  # (causality, type, variability, feedthrough)
        ranges[name] = {v.name: (float(v.min) if v.min is not None else None,
                                 float(v.max) if v.max is not None else None)
                        for v in md.modelVariables if v.type == "Real"}
        if comp.fmu not in hashes:
            hashes[comp.fmu] = fmu_hash(path)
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

    Parameters
    ----------
    path : str or pathlib.Path
        The campaign scenario file.
    n_cases : int, optional
        Number of cases (default: ``campaign.cases``).
    fmu_dir : pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when needed).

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
    sc, digest = load_scenario(path)
    if sc.campaign is None:
        raise CampaignError(f"{path}: no [campaign] section (see orchestration/campaign_schema.py)")
    variables, ranges, hashes, fdir = _fmu_tables(sc, str(path), fmu_dir)
    probs = campaign_fmu_problems(sc, variables, ranges)
    if probs:
        raise ScenarioError(str(path), probs)
    plan = sample_plan(sc, n_cases, hashes)
    extra, hist = _needed_columns(sc, variables)
    first = case_scenario(sc, plan.cases[0], extra)
    check_against_fmus(first, variables, f"{path} (case 0 of the campaign)")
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
    """Counts, the pass rate and each criterion's pass rate of the finished rows.

    Parameters
    ----------
    rows : list of dict
        The finished case rows.
    total : int
        Number of cases of the campaign.

    Returns
    -------
    dict
        ``cases_total``, ``cases_done``, ``passed``, ``failed``, ``errors``, ``pass_rate``,
        ``criteria`` (per criterion: passed, evaluated, pass_rate), ``failed_cases``,
        ``error_cases``.
    """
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
    progress : print the set-up steps and a progress bar.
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
    tasks = [CaseTask(c, sc, str(path), str(fdir) if fdir else None, extra, hist, plan.fmu_hashes) for c in todo]
    n_total = len(plan.cases)
    done_before = sum(1 for cid in rows if cid in planned)
    prog = CampaignProgress(n_total, done_before, progress)
    n_workers = max(1, int(workers or min(os.cpu_count() or 1, max(1, len(tasks)))))
    if progress:
        where = f"Dask scheduler {scheduler}" if scheduler else f"{n_workers} local worker(s)"
        print(f"campaign {sc.scenario.name}: {n_total} cases ({done_before} done before), {len(tasks)} to run on "
              f"{where}; results in {out_dir}", file=sys.stderr, flush=True)

    def handle(outcome: dict) -> None:
        with sigint_deferred():  # a Ctrl-C never tears a row: it is raised after the writes
            row = store.record(outcome)
            rows[int(row["case_id"])] = row
            store.write_csv({k: v for k, v in rows.items() if k in planned})
        prog.count(row)

    interrupted = False
    if tasks:
        if scheduler:
            interrupted = run_dask(tasks, scheduler, handle, prog)
        else:
            interrupted = run_local(tasks, n_workers, sc.campaign.max_cases_per_worker, handle, prog)
    ran_now = prog.n - done_before
    mine = [rows[k] for k in sorted(rows) if k in planned]
    store.write_csv({r["case_id"]: r for r in mine})
    wall = time.perf_counter() - t_wall
    summary = summarize(mine, n_total)
    summary.update({"scenario": str(path), "scenario_sha256": digest, "fingerprint": plan.fingerprint,
                    "seed": plan.seed, "scheduler": scheduler, "workers": None if scheduler else n_workers,
                    "ran_now": ran_now,
                    "wall_time_s_now": wall, "cases_per_min_now": prog.rate_per_min()})
    (store.dir / "summary.json").write_text(jsonio.dumps(summary, indent=1, default=jsonable))
    stopped = interrupted or (max_new_cases is not None and len(mine) < n_total)
    if stopped:
        prog.close(f"campaign interrupted: {len(mine)} of {n_total} cases finished and kept in {out_dir}/cases.jsonl; "
                   f"resume with the same command (hsv-cosim campaign {path} -o {out_dir})")
    else:
        prog.close()
        if plots and mine:
            plot_campaign(store.dir)
    return CampaignResult(store.dir, n_total, len(mine), summary["passed"], summary["failed"], summary["errors"],
                          stopped, ran_now, wall, prog.rate_per_min(), summary)
