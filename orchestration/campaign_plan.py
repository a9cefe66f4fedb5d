"""The plan of a robustness campaign: every case drawn up front, and a case's scenario.

Every case is drawn up front (:func:`sample_plan`) from one
``numpy.random.Generator(PCG64(seed))``: a (cases x dispersions) block of 53-bit integers, case
after case, each dispersion in file order, turned into a uniform in (0, 1) and through the
inverse CDF into the sample (one uniform per value, for every distribution).  Case i's values
therefore depend only on the seed and the dispersions -- not on the worker count, on the order
in which cases finish, on a resume, or on ``--cases`` (the first N cases of the file's plan).
A sensor component (``fmu = "sensor"``) gets ``noise_seed`` = a function of (seed, case index,
component), so its noise differs between cases and repeats with the case.  The cases whose
histories are kept even if they pass (``keep_sample``) are drawn up front too.  The plan carries
a *fingerprint*: the SHA-256 of the validated scenario (without ``campaign.cases`` and
``max_cases_per_worker``) and of the FMUs' source hashes.

A case is the base scenario with the case's values set on its components
(:func:`case_scenario`: a value replaces the scenario's own setting of the same parameter;
``_ft``/``_deg`` keys are taken by their SI name).  The rest of the campaign is
:mod:`orchestration.campaign`.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from scipy.special import ndtr, ndtri

from .campaign_schema import NOISE_SEED_PARAMETER, SENSOR_FMU, CampaignSpec
from .scenario import Scenario
from .scenario_units import si_parameter_name

PLAN_FORMAT = 1
_UNIFORM_BITS = 53


class CampaignError(ValueError):
    """A campaign cannot start or resume (the message says why and what to do)."""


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
        """The plan as the JSON data of ``plan.json``.

        Parameters
        ----------
        source : str
            The scenario file.
        digest : str
            Its SHA-256.

        Returns
        -------
        dict
            ``format``, the scenario's file and hash, the fingerprint, the seed, the counts, the FMU
            hashes, the scenario model and each case.
        """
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
    """The validated scenario as JSON data without the settings that do not change a case.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.

    Returns
    -------
    dict
        ``sc`` dumped to JSON data, without ``campaign.cases`` and ``max_cases_per_worker`` (the
        scenario part of the plan's fingerprint).
    """
    d = sc.model_dump(mode="json", by_alias=True)
    if d.get("campaign"):
        d["campaign"].pop("cases", None)
        d["campaign"].pop("max_cases_per_worker", None)
    return d


def fmu_hash(path) -> str:
    """What a plan pins of an FMU file: the project build's source hash (its ``.build.json``),
    else the SHA-256 of the file (a user's FMU).

    Parameters
    ----------
    path : pathlib.Path
        The FMU file.

    Returns
    -------
    str
        The hash.
    """
    path = Path(path)
    try:
        return json.loads(path.with_name(path.name + ".build.json").read_text())["source_hash"]
    except (OSError, ValueError, KeyError):
        return hashlib.sha256(path.read_bytes()).hexdigest()


def sample_plan(sc: Scenario, n_cases: int | None = None, fmu_hashes: dict[str, str] | None = None) -> Plan:
    """Every case of the campaign (the first ``n_cases``, default ``campaign.cases``).

    Parameters
    ----------
    sc : Scenario
        The validated campaign scenario.
    n_cases : int, optional
        Number of cases (default: ``campaign.cases``), >= 1.
    fmu_hashes : dict of str to str, optional
        FMU name -> SHA-256 (part of the plan's fingerprint).

    Returns
    -------
    Plan
        The cases (dispersed SI parameter values ``component.parameter`` and noise seeds), the
        fingerprint, the seed and the FMU hashes.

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
    """The scenario of one case.

    Parameters
    ----------
    base : Scenario
        The campaign's scenario.
    case : CasePlan
        The case's values (SI keys, each replacing any setting of the same parameter).
    extra_columns : iterable of str
        Added to the output selection (the variables the criteria and metrics need).

    Returns
    -------
    Scenario
        ``base`` with the case's values, without ``[campaign]``.
    """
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
    # a case's rows are read back from the .npz and a kept case keeps only the .npz: no CSV text
    # (a 2200-s case: 22,000 rows formatted for nothing)
    outputs["formats"] = ["npz"]
    d["scenario"]["description"] = (f"case {case.case_id} of the campaign of {base.scenario.name!r} (seed "
                                    f"{base.campaign.seed if base.campaign else '-'}); "
                                    + d["scenario"].get("description", ""))
    return Scenario.model_validate(d)
