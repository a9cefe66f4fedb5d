"""The Python API for notebooks and scripts: run a scenario, the reference or a campaign, and
load what it wrote, as arrays with the units in their names and a typed record.

The command line uses these same functions (``hsv-cosim run`` is :func:`run_scenario`,
``hsv-cosim reference`` is :func:`run_reference`): there is no second code path.

Example::

    from orchestration import api
    run = api.run_scenario("trim_hold", "results/th", scenario__stop_time_s=10.0,
                           components__controller__parameters__k1_1_s=0.2)
    run.record.completed, run.record.statistics.accepted_steps
    run.data["plant.altitude_m"]          # a column: time histories in SI, unit in the name
    run.to_pandas()                       # a DataFrame, where pandas is installed

**Why a structured array and not a pandas DataFrame.**  The FMUs pin the packages they run on
and the master needs numpy only; pandas (and its dependencies) would become a dependency of
every install and every FMU host for a table that a numpy structured array holds as well:
``run.data["plant.mach"]`` is a column, ``run.data[100]`` a row, and every column's name carries
its SI unit (``_m``, ``_rad``, ``_m_s``, ...; :attr:`RunData.units` gives them as FMI unit
strings).  :meth:`RunData.to_pandas` gives a DataFrame indexed by time where pandas is
installed (``pip install 'hsv-cosim[pandas]'``).

**Overrides.**  ``**overrides`` change keys of the scenario file before it runs, the nesting
written with double underscores: ``scenario__stop_time_s=10.0`` is ``[scenario] stop_time_s``,
``components__plant__parameters__init_altitude_ft=100000.0`` is
``[components.plant.parameters] init_altitude_ft``.  The changed scenario is validated like a
file (every mistake named) and written into the output folder as ``scenario.toml``; the run's
``metadata.json`` records it.
"""
from __future__ import annotations

import json
import math
import tempfile
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fmus.hsv_fmu_support.units import unit_for_name

from .progress import setup_step
from .results import RunFolderError
from .results import load_results as _load_results
from .shipped import resolve_scenario, unknown_scenario_problem

#: the time column of every result array
TIME = "time_s"


@dataclass(frozen=True)
class RunStatistics:
    """What the master counted (``metadata.json`` ``"statistics"``)."""

    accepted_steps: int
    rejected_steps: int
    smallest_step_s: float | None
    largest_step_s: float | None
    wall_time_s: float
    master_time_s: float
    raw: dict = field(repr=False, default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict) -> "RunStatistics":
        """The statistics of a run's ``statistics`` metadata record (NaN or 0 for a missing entry).

        Parameters
        ----------
        d : dict
            The record (``accepted_steps``, ``rejected_steps``, ``smallest_step_s``,
            ``largest_step_s``, ``wall_time_s``, ``master_time_s``, ...).

        Returns
        -------
        RunStatistics
            The statistics (times in s), with the whole record as ``raw``.
        """
        def num(key, default=math.nan):
            v = d.get(key)
            return default if v is None else v
        return cls(int(num("accepted_steps", 0)), int(num("rejected_steps", 0)),
                   d.get("smallest_step_s"), d.get("largest_step_s"), float(num("wall_time_s")),
                   float(num("master_time_s")), dict(d))


@dataclass(frozen=True)
class RunRecord:
    """The metadata of a run (or reference) folder, typed; :attr:`metadata` is all of it."""

    out_dir: Path
    scenario_name: str
    completed: bool
    interrupted: bool
    stop_reason: str
    start_time_s: float
    stop_time_s: float
    end_time_s: float
    wall_time_s: float
    statistics: RunStatistics
    #: each active limit of the controller (``metadata.json`` ``"limits"``), if reported
    limits: dict
    metadata: dict = field(repr=False)
    #: result files that could not be written (a full disk), with the reason
    problems: tuple[str, ...] = ()

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per second of the loop."""
        w = self.statistics.wall_time_s
        return (self.end_time_s - self.start_time_s) / w if w and w > 0 else math.nan

    @classmethod
    def from_metadata(cls, out_dir: Path, meta: dict, problems=()) -> "RunRecord":
        """The record of a run folder from its ``metadata.json`` contents.

        Parameters
        ----------
        out_dir : pathlib.Path
            The run folder.
        meta : dict
            The metadata.
        problems : sequence of str, optional
            Result files that could not be written.

        Returns
        -------
        RunRecord
            Name, completion, stop reason, times [s] (NaN when missing), statistics and limits.
        """
        def num(key):
            v = meta.get(key)
            return math.nan if v is None else float(v)
        return cls(Path(out_dir), str((meta.get("scenario") or {}).get("name", "")),
                   bool(meta.get("completed")), bool(meta.get("interrupted")),
                   str(meta.get("stop_reason", "")), num("start_time_s"), num("stop_time_s"),
                   num("end_time_s"), num("wall_time_s"),
                   RunStatistics.from_dict(meta.get("statistics") or {}),
                   dict(meta.get("limits") or {}), meta, tuple(problems))


@dataclass(frozen=True)
class RunData:
    """A run folder's time histories and record."""

    #: structured array: ``time_s`` and one field per recorded variable (``plant.altitude_m``)
    data: np.ndarray
    record: RunRecord
    #: column -> FMI unit string ("m", "rad", "m/s", ...; "1" for a dimensionless one)
    units: dict[str, str]

    @property
    def columns(self) -> list[str]:
        return list(self.data.dtype.names)

    def to_pandas(self):
        """The time histories as a pandas DataFrame indexed by ``time_s`` (pandas needed)."""
        try:
            # lazy: pandas is optional (hsv-cosim[pandas]) and costs 0.28 s to import (measured); only to_pandas needs it
            import pandas as pd
        except ImportError:
            raise ImportError("RunData.to_pandas needs pandas: pip install 'hsv-cosim[pandas]'"
                              " (RunData.data is the same table as a numpy structured array)") from None
        frame = pd.DataFrame({name: self.data[name] for name in self.columns})
        return frame.set_index(TIME)


def _unit_of(column: str) -> str:
    unit = unit_for_name(column.split(".", 1)[-1])
    return unit.name if unit is not None else "1"


def _as_structured(columns: dict[str, np.ndarray]) -> np.ndarray:
    names = [TIME] + [n for n in columns if n != TIME]
    n = len(columns[TIME]) if TIME in columns else 0
    out = np.empty(n, dtype=[(name, np.float64) for name in names])
    for name in names:
        out[name] = np.asarray(columns[name], dtype=np.float64)
    return out


def load_results(run_dir: str | Path) -> RunData:
    """The time histories and record of a run or reference folder (``-o DIR`` of
    ``hsv-cosim run`` / ``reference``); raises :class:`~orchestration.results.RunFolderError`
    for a folder that is not one.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        The run or reference folder.

    Returns
    -------
    RunData
        The columns as a structured array, the run record and the unit of each column.

    Raises
    ------
    RunFolderError
        For a folder that is not a run or reference folder.
    """
    run_dir = Path(run_dir)
    columns, meta = _load_results(run_dir)
    data = _as_structured(columns)
    return RunData(data, RunRecord.from_metadata(run_dir, meta),
                   {name: ("s" if name == TIME else _unit_of(name)) for name in data.dtype.names})


def _override(doc: dict, key: str, value: Any) -> None:
    parts = key.split("__")
    node = doc
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ValueError(f"override {key!r}: {part!r} is not a table in the scenario")
        node = child
    node[parts[-1]] = value


def scenario_file(path_or_name: str | Path, folder: Path, **overrides) -> Path:
    """The scenario to run: the file (or shipped scenario) itself, or, with ``overrides``, a
    copy with them applied, written to ``folder/scenario.toml``.

    Parameters
    ----------
    path_or_name : str or pathlib.Path
        A scenario file or a shipped scenario's name.
    folder : pathlib.Path
        Where the copy with the overrides is written (created if needed).
    **overrides
        Scenario settings to change, ``table__key=value`` (``__`` separates the TOML tables,
        e.g. ``scenario__stop_time_s=30.0``).

    Returns
    -------
    pathlib.Path
        The scenario file to run.

    Raises
    ------
    ScenarioError
        If the scenario does not exist or cannot be read as TOML.
    ValueError
        If an override's table path names a value that is not a table.
    """
    # lazy: orchestration.scenario (pydantic) adds 0.12 s to the 0.07 s of this module (measured);
    # loading results needs numpy only
    from .scenario import ScenarioError
    path = resolve_scenario(path_or_name)
    if not path.exists():
        raise ScenarioError(str(path_or_name), [unknown_scenario_problem()])
    if not overrides:
        return path
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), [f"cannot be read as TOML: {exc}"]) from None
    # lazy: the scenario writer pulls in orchestration.scenario (pydantic), 0.11 s (measured)
    from .scenario_toml import document_to_toml
    for key, value in overrides.items():
        _override(doc, key, value)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "scenario.toml"
    out.write_text(document_to_toml(doc, f"{path.name} with the overrides {sorted(overrides)} (orchestration.api)"))
    return out


def run_scenario(path_or_name: str | Path, out_dir: str | Path | None = None, *,
                 fmu_dir: str | Path | None = None, progress: bool = False,
                 **overrides) -> RunData:
    """Co-simulate a scenario (a file or a shipped scenario's name) with the FMUs, as
    ``hsv-cosim run`` does, and return what it wrote.

    ``out_dir`` defaults to a new temporary folder.  The scenario is validated first (the
    schema, the FMUs' model descriptions, the plants' initial conditions: every problem at once,
    :class:`~orchestration.scenario.ScenarioError`).  A run stopped by the FMUs, the master or
    Ctrl-C returns with ``record.completed`` false and its reason; see
    :func:`orchestration.run.run_scenario` for the exceptions before the loop.

    Parameters
    ----------
    path_or_name : str or pathlib.Path
        A scenario file or a shipped scenario's name.
    out_dir : str or pathlib.Path, optional
        The output folder (default: a new temporary folder).
    fmu_dir : str or pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when needed).
    progress : bool, optional
        Print the set-up steps and the run's progress.
    **overrides
        Scenario settings to change, ``table__key=value`` (``__`` separates the TOML tables,
        e.g. ``scenario__stop_time_s=30.0``).

    Returns
    -------
    RunData
        What the run wrote (see :func:`load_results`).

    Raises
    ------
    ScenarioError
        For every problem of the scenario, against the FMUs and the initial conditions too.
    """
    # lazy: the run and its composition root (FMI, fmpy, the numba kernels) cost 0.9 s to import
    # (measured); loading results needs numpy only
    from .composition import validate_scenario
    from .run import run_scenario as _run
    from .scenario import load_scenario
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="hsv_run_"))
    fmus = Path(fmu_dir) if fmu_dir is not None else None
    path = scenario_file(path_or_name, out, **overrides)
    load_scenario(path)  # the file's own mistakes first, before any set-up is announced
    with setup_step("checking the scenario and preparing the FMUs (built on a first run or after"
                    " an edit)", enabled=progress, kernels=True):
        validate_scenario(path, fmus)
    res = _run(path, out, fmu_dir=fmus, progress=progress)
    return _loaded(res)


def run_reference(path_or_name: str | Path, out_dir: str | Path | None = None, *,
                  method: str = "dopri54", **overrides) -> RunData:
    """The scenario's commands through the monolithic reference (one ODE: truth model,
    actuators, controller), as ``hsv-cosim reference`` does; same result format as a run.

    Parameters
    ----------
    path_or_name : str or pathlib.Path
        A scenario file or a shipped scenario's name.
    out_dir : str or pathlib.Path, optional
        The output folder (default: a new temporary folder).
    method : str, optional
        The integrator (as :func:`hsv_components.analysis.reference.simulate`).
    **overrides
        Scenario settings to change, ``table__key=value`` (``__`` separates the TOML tables,
        e.g. ``scenario__stop_time_s=30.0``).

    Returns
    -------
    RunData
        What the reference wrote (see :func:`load_results`).

    Raises
    ------
    ScenarioError
        For a problem of the scenario or its initial conditions.
    """
    # lazy: the reference path (numba kernels, scipy) costs 0.9 s to import (measured); loading
    # results needs numpy only
    from .composition import check_initial_conditions
    from .scenario import load_scenario
    from .scenario_reference import run_reference as _ref
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="hsv_reference_"))
    path = scenario_file(path_or_name, out, **overrides)
    check_initial_conditions(load_scenario(path)[0], str(path))
    return _loaded(_ref(path, out, method=method))


def _loaded(res) -> RunData:
    """What a run returned, read back from its folder (the record from the run itself)."""
    record = RunRecord.from_metadata(res.out_dir, res.metadata, res.problems)
    try:
        return replace(load_results(res.out_dir), record=record)
    except RunFolderError:  # no readable rows (a full disk): the record alone
        return RunData(_as_structured({TIME: np.empty(0)}), record, {TIME: "s"})


@dataclass(frozen=True)
class CampaignData:
    """A campaign folder: one row per finished case and the summary."""

    #: structured array, one row per case: ``case_id``, ``passed``, ``completed``,
    #: ``end_time_s``, the sampled parameters (``param.<name>``) and the metrics
    cases: np.ndarray
    #: ``summary.json`` (pass rates per criterion, counts), {} while none is written
    summary: dict
    out_dir: Path

    def to_pandas(self):
        """The cases as a pandas DataFrame indexed by ``case_id`` (pandas needed)."""
        try:
            # lazy: pandas is optional (hsv-cosim[pandas]) and costs 0.28 s to import (measured); only to_pandas needs it
            import pandas as pd
        except ImportError:
            raise ImportError("CampaignData.to_pandas needs pandas: pip install 'hsv-cosim[pandas]'") from None
        return pd.DataFrame({n: self.cases[n] for n in self.cases.dtype.names}).set_index("case_id")


def load_campaign(campaign_dir: str | Path) -> CampaignData:
    """The finished cases and the summary of a campaign folder (``hsv-cosim campaign -o DIR``).

    Parameters
    ----------
    campaign_dir : str or pathlib.Path
        The campaign folder.

    Returns
    -------
    CampaignData
        The cases as a structured array (one row per case, sorted by case), the summary
        (empty if ``summary.json`` is missing) and the folder.

    Raises
    ------
    RunFolderError
        If the folder has neither ``plan.json`` nor ``cases.jsonl``.
    """
    # lazy: the campaign store pulls scipy.special in through the plan, 0.3 s (measured); loading
    # a run's results needs numpy only
    from .campaign_store import CampaignStore
    folder = Path(campaign_dir)
    if not (folder / "cases.jsonl").is_file() and not (folder / "plan.json").is_file():
        raise RunFolderError(f"{folder}: not a campaign folder (no plan.json or cases.jsonl)")
    rows, _ = CampaignStore(folder).read_rows()
    ordered = [rows[k] for k in sorted(rows)]
    names = list(dict.fromkeys(k for r in ordered for k in r))
    dtypes = []
    for n in names:
        vals = [r.get(n) for r in ordered]
        if all(isinstance(v, bool) for v in vals if v is not None):
            dtypes.append((n, np.bool_))
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals if v is not None):
            dtypes.append((n, np.float64 if n != "case_id" else np.int64))
        else:
            dtypes.append((n, object))
    cases = np.empty(len(ordered), dtype=dtypes)
    for i, r in enumerate(ordered):
        for n, dt in dtypes:
            v = r.get(n)
            cases[i][n] = (math.nan if v is None and dt == np.float64 else v)
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {}
    return CampaignData(cases, summary, folder)
