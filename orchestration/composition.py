"""The composition root: a validated scenario -> its FMUs -> an initialized master.

The one place that turns a :class:`~orchestration.scenario.Scenario` into running FMUs:
:func:`fmu_paths` builds the project's FMUs (cached by a hash of their sources),
:func:`component_fmus` / :func:`check_scenario_fmus` read each component's model description and
check the scenario against it, :func:`instantiate` makes the
:class:`~orchestration.master.Master` with the scenario's options and connections, and
:func:`initialize` applies the parameters, the start events and the initial links (the plant's
trim inputs become the actuators' initial positions and the IMC controller's trim offset).
:func:`orchestration.run.run_scenario` (and so every case of a campaign, every Python-API run),
:mod:`orchestration.ssp` and :mod:`orchestration.campaign` use it; nothing else builds a master
from a scenario.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from fmpy import read_model_description

from fmus.build import FMUS, build_fmu, default_fmu_dir, shared_kernel_cache
from fmus.hsv_fmu_support import plant
from hsv_components import jit
from hsv_components.operating_points.envelope import explain_untrimmable
from hsv_components.physics.params import DISPERSION_MULTIPLIERS

from .fmi_binding import FmuInstance
from .master import Connection, Master, MasterError, MasterOptions
from .scenario import Scenario, ScenarioError, check_against_fmus, load_scenario, variable_table
from .step_control import StepControlParams

#: scenario component ``fmu`` names -> model identifiers of the project's FMUs
BUILTIN_MODEL_IDENTIFIERS = {
    "plant": "HsvTruthModelPlant", "cdm_plant": "HsvCdmPlant", "actuator": "HsvActuator",
    "imc_controller": "HsvImcController", "lqr_controller": "HsvLqrController",
    "zero_dynamics_controller": "HsvZeroDynamicsController",
    "sensor": "HsvSensor",
}
#: initial links applied for the built-in FMUs when the scenario does not say otherwise:
#: (source component kind, output) -> (target component kind, parameter)
DEFAULT_INITIAL_LINKS = (
    (("plant", "trim_elevator_rad"), ("actuator", "init_elevator_rad")),
    (("plant", "trim_fuel_air_ratio"), ("actuator", "init_fuel_air_ratio")),
    (("cdm_plant", "trim_elevator_rad"), ("actuator", "init_elevator_rad")),
    (("cdm_plant", "trim_fuel_air_ratio"), ("actuator", "init_fuel_air_ratio")),
    # the IMC controller's trim offset (used when its parameter trim_offset is true)
    (("plant", "trim_elevator_rad"), ("imc_controller", "trim_elevator_rad")),
    (("plant", "trim_fuel_air_ratio"), ("imc_controller", "trim_fuel_air_ratio")),
    (("cdm_plant", "trim_elevator_rad"), ("imc_controller", "trim_elevator_rad")),
    (("cdm_plant", "trim_fuel_air_ratio"), ("imc_controller", "trim_fuel_air_ratio")),
)



def fmu_paths(sc: Scenario, fmu_dir: Path | None = None, build: bool = True) -> dict[str, Path]:
    """The built-in FMUs the scenario uses, built (or taken from the cache) into ``fmu_dir``.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    fmu_dir : Path, optional
        Where the FMUs are built and cached (default :func:`fmus.build.default_fmu_dir`).
    build : bool, optional
        False: take the FMU files in ``fmu_dir`` as they are, built or not current (a campaign's
        case: its parent built them once, and every case runs that one build).

    Returns
    -------
    dict
        Component ``fmu`` kind (``"plant"``, ``"actuator"``, ...) -> FMU file.

    Raises
    ------
    MasterError
        A kind whose FMU is not part of this build, or (``build=False``) not in ``fmu_dir``.
    """
    need = {c.fmu for c in sc.components.values() if c.fmu in BUILTIN_MODEL_IDENTIFIERS}
    paths: dict[str, Path] = {}
    if need:
        dest = fmu_dir or default_fmu_dir()
        by_id = {s.model_identifier: s for s in FMUS}
        for kind in sorted(need):
            spec = by_id.get(BUILTIN_MODEL_IDENTIFIERS[kind])
            if spec is None:
                raise MasterError(f"fmu={kind!r}: the FMU {BUILTIN_MODEL_IDENTIFIERS[kind]} is not part of "
                                  f"this build (available: {sorted(by_id)})")
            if build:
                paths[kind] = build_fmu(spec, dest).path
                continue
            path = Path(dest) / f"{spec.model_identifier}.fmu"
            if not path.is_file():
                raise MasterError(f"fmu={kind!r}: {path} does not exist, and this run builds no FMU "
                                  "(a campaign's case runs the FMUs its campaign built)")
            paths[kind] = path
    return paths


def component_fmus(sc: Scenario, source: str, fmu_dir: Path | None = None,
                   build: bool = True) -> dict[str, tuple[Path, Any]]:
    """Each component's FMU file and model description (the built-in FMUs built if their
    sources changed; nothing is instantiated).

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    source : str
        The scenario's file name (in the error messages).
    fmu_dir : pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when their sources changed).
    build : bool, optional
        False: the FMUs in ``fmu_dir`` as they are (:func:`fmu_paths`).

    Returns
    -------
    dict
        Component name -> ``(FMU path, model description)``.

    Raises
    ------
    ScenarioError
        Naming each component whose FMU file does not exist or is not a readable FMU.
    """
    paths = fmu_paths(sc, fmu_dir, build)
    out, probs = {}, []
    for name, comp in sc.components.items():
        path = Path(paths.get(comp.fmu) or comp.fmu)
        if not path.is_file():
            probs.append(f"components.{name}.fmu={comp.fmu!r}: no such file")
            continue
        try:
            out[name] = (path, read_model_description(str(path), validate=True))
        except Exception as exc:  # a zip without a valid modelDescription.xml
            probs.append(f"components.{name}.fmu={comp.fmu!r}: not a readable FMU ({type(exc).__name__}: {exc})")
    if probs:
        raise ScenarioError(source, probs)
    return out


def check_scenario_fmus(sc: Scenario, source: str, fmu_dir: Path | None = None,
                        build: bool = True) -> dict[str, Path]:
    """:func:`component_fmus`, then the scenario checked against the model descriptions.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    source : str
        The scenario's file, for the messages.
    fmu_dir : Path, optional
        Where the built-in FMUs are built and cached.
    build : bool, optional
        False: the FMUs in ``fmu_dir`` as they are (:func:`fmu_paths`).

    Returns
    -------
    dict
        Component name -> its FMU file.

    Raises
    ------
    ScenarioError
        Every problem of the scenario against the FMUs
        (:func:`~orchestration.scenario.check_against_fmus`).
    """
    fmus = component_fmus(sc, source, fmu_dir, build)
    check_against_fmus(sc, {n: variable_table(md) for n, (_, md) in fmus.items()}, source)
    use_shared_kernels(p for p, _ in fmus.values())
    return {n: p for n, (p, _) in fmus.items()}


def use_shared_kernels(fmu_files) -> None:
    """The kernels compiled at the FMUs' build (``<FMU folder>/.kernel_cache``) as a read-only
    kernel cache of this process, for the scenario checks (trims) before the FMUs load.

    Parameters
    ----------
    fmu_files : iterable of path-like
        The scenario's FMU files; the cache of each one's folder is added.
    """
    if jit.JIT_ENABLED:
        for folder in {shared_kernel_cache(Path(p).parent) for p in fmu_files}:
            jit.add_kernel_cache_dir(folder)


def validate_scenario(path: str | Path, fmu_dir: Path | None = None, schema_only: bool = False):
    """Everything ``hsv-cosim validate`` checks, every problem at once: the schema and the
    cross-field rules (:func:`~orchestration.scenario.load_scenario`), the FMUs' model
    descriptions (unless ``schema_only``; the built-in FMUs are built if needed) and the plants'
    initial conditions (:func:`initial_condition_problems`).  Returns (Scenario, sha256).

    Parameters
    ----------
    path : str or pathlib.Path
        The scenario file.
    fmu_dir : pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when their sources changed).
    schema_only : bool, optional
        Skip the FMU checks (the schema and the initial conditions only).

    Returns
    -------
    tuple
        ``(Scenario, sha256 of the file)``.

    Raises
    ------
    ScenarioError
    """
    sc, digest = load_scenario(path)
    probs = []
    if not schema_only:
        try:
            check_scenario_fmus(sc, str(path), fmu_dir)
        except ScenarioError as exc:
            probs += exc.problems
    # a component whose parameters the FMU check refused is not trimmed as well (one mistake, one line)
    refused = {p.split(".", 2)[1] for p in probs if p.startswith("components.")}
    probs += [p for p in initial_condition_problems(sc) if p.split(".", 2)[1].split(" ")[0] not in refused]
    if probs:
        raise ScenarioError(str(path), probs)
    return sc, digest


def instantiate(sc: Scenario, paths: dict[str, Path]) -> Master:
    """Instantiate each component's FMU and make the master with the scenario's options and
    connections.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    paths : dict
        Component name -> FMU file (:func:`check_scenario_fmus`).

    Returns
    -------
    Master
        Not initialized yet (:func:`initialize`).  The FMUs are closed if this fails.
    """
    instances = []
    try:
        for name in sc.components:
            instances.append(FmuInstance(name, str(paths[name])))
        m = sc.master
        options = MasterOptions(mode=m.mode, exchange=m.exchange, fixed_step_s=m.fixed_step_s,
                                step_control=StepControlParams(
                                    h_min_s=m.h_min_s, h_max_s=m.h_max_s, h_initial_s=m.h_initial_s,
                                    rtol=m.rtol, atol=m.atol, safety=m.safety, grow_max=m.grow_max,
                                    shrink_min=m.shrink_min, stop_stretch=m.stop_stretch),
                                monitored=tuple(m.monitored), tolerances=m.si_tolerances(),
                                error_estimates=dict(m.error_estimates))
        conns = [Connection.parse(c.source, c.target) for c in sc.connections]
        return Master(instances, conns, options, start_time_s=sc.scenario.start_time_s)
    except BaseException:
        for i in instances:
            i.close()
        raise


def build_master(sc: Scenario, source: str, fmu_dir: Path | None = None) -> Master:
    """Check the scenario against the FMUs' model descriptions, instantiate them, make the master.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    source : str
        The scenario's file name (in the error messages).
    fmu_dir : pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when their sources changed).

    Raises
    ------
    ScenarioError
        For every problem of the scenario against the FMUs.

    Returns
    -------
    Master
        :func:`instantiate` of :func:`check_scenario_fmus`; not initialized yet.
    """
    return instantiate(sc, check_scenario_fmus(sc, source, fmu_dir))


def initialize(master: Master, sc: Scenario) -> None:
    """Parameters, then initialization in exchange order with the initial links applied.

    Parameters
    ----------
    master : Master
        From :func:`instantiate`.
    sc : Scenario
        Its scenario: the components' parameters, the ``set`` events at the start time (start
        values) and, for the built-in FMUs, :data:`DEFAULT_INITIAL_LINKS` where the scenario does
        not set the target parameter itself.
    """
    kinds = {n: c.fmu for n, c in sc.components.items()}
    links = []
    for (sk, sv), (tk, tv) in DEFAULT_INITIAL_LINKS:
        for sn, skind in kinds.items():
            for tn, tkind in kinds.items():
                if skind == sk and tkind == tk and tv not in sc.components[tn].si_parameters():
                    links.append((sn, sv, tn, tv))
    start = {n: c.si_parameters() for n, c in sc.components.items()}
    for e in sorted(sc.events, key=lambda e: e.time_s):
        if e.time_s <= sc.scenario.start_time_s and e.action == "set":
            inst, var = e.variable.split(".", 1)
            start.setdefault(inst, {})[var] = e.si_value()
    master.initialize(start, stop_time_s=sc.scenario.stop_time_s, initial_links=links)


def plant_support():
    """``fmus/hsv_fmu_support/plant.py``: the plant FMU's parameter record and start values."""
    return plant


def initial_condition_problems(sc: Scenario) -> list[str]:
    """The problems of the plants' initial conditions that need no FMU: a truth-model plant
    (``fmu = "plant"``) with ``init_mode = 0`` starts on the trim at its ``init_mach``,
    ``init_altitude_m`` and ``init_flight_path_angle_rad`` (with its ``vehicle_parameters_json``,
    ``flexible`` and dispersion multipliers, as the plant FMU trims); a condition without a trim
    is reported with the binding limit and the highest trimmable altitude at that Mach
    (:func:`hsv_components.operating_points.envelope.explain_untrimmable`).  Parameters of a wrong type are left
    to the check against the FMU (nothing is coerced here either).

    Parameters
    ----------
    sc : Scenario
        The validated scenario.

    Returns
    -------
    list of str
        One message per plant start without a trim; empty if none.
    """
    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    probs = []
    for name, comp in sc.components.items():
        if comp.fmu != "plant":
            continue
        values = comp.si_parameters()
        plant = plant_support()
        mode = values.get("init_mode", 0)
        reals = ["init_mach", "init_altitude_m", "init_flight_path_angle_rad"] + [
            n for n in DISPERSION_MULTIPLIERS if n in values]
        if (not isinstance(mode, int) or isinstance(mode, bool)
                or any(k in values and not number(values[k]) for k in reals)
                or not isinstance(values.get("flexible", True), bool)
                or not isinstance(values.get("vehicle_parameters_json", ""), str)):
            continue  # a parameter of the wrong type: check_against_fmus names it
        if mode != 0:
            continue
        mach = float(values.get("init_mach", plant.DEFAULT_INIT_MACH))
        h = float(values.get("init_altitude_m", plant.DEFAULT_INIT_ALTITUDE_M))
        gamma = float(values.get("init_flight_path_angle_rad", 0.0))
        multipliers = {n: float(values[n]) for n in DISPERSION_MULTIPLIERS if n in values}
        json_text = values.get("vehicle_parameters_json", "")
        try:
            params = plant.vehicle_parameters(json_text, values.get("flexible", True), multipliers)
        except ValueError as exc:  # what the plant FMU would refuse at initialization
            probs.append(f"components.{name}.parameters: {exc}")
            continue
        msg = explain_untrimmable(mach, h, gamma, params=params)  # None: it trims
        if msg is None:
            continue
        given = ", ".join(f"{k}={v!r}" for k, v in comp.parameters.items()
                          if k.startswith(("init_mach", "init_altitude", "init_flight_path_angle")))
        probs.append(f"components.{name}.parameters ({given or 'the default start'}; init_mode = 0 starts"
                     f" the plant on the trim): {msg}")
    return probs


def check_initial_conditions(sc: Scenario, source: str) -> None:
    """Raise :class:`ScenarioError` listing :func:`initial_condition_problems`, if any.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    source : str
        The scenario's file name (in the error messages).

    Raises
    ------
    ScenarioError
        One line per plant start without a trim.
    """
    probs = initial_condition_problems(sc)
    if probs:
        raise ScenarioError(source, probs)
