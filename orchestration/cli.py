"""The ``hsv-cosim`` command line.

Sub-commands so far (the truth model, its trim, linearization, calibration and the CDM):

* ``hsv-cosim trim --mach 8.89 --altitude-ft 104007 --gamma-deg 0 [--json]
  [--multiplier drag_multiplier=1.1 ...]`` (the dispersion multipliers of the truth model)
* ``hsv-cosim linearize --mach 8.89 --altitude-ft 104007 [--json]``
* ``hsv-cosim envelope [--json] [-o DIR] [--write]``: the trimmable envelope (trims over M x h,
  highest trimmable altitude and ceilings per Mach; ``hsv_components/operating_points/envelope/``)
* ``hsv-cosim calibrate [--write]``
* ``hsv-cosim cdm-fit [--write]`` and ``hsv-cosim cdm-validate [--json]``
* ``hsv-cosim report [-o DIR]``: trims, linearization, CDM fit and validation, with plots.
* ``hsv-cosim build-fmus [-o DIR] [--force]``: build every FMU of ``fmus/build.py`` (cached by a
  hash of their sources; default DIR: the per-user FMU cache, :func:`fmus.build.default_fmu_dir`).
* ``hsv-cosim campaign SCENARIO [-o DIR] [--workers N] [--scheduler ADDRESS] [--cases N] [--restart]``:
  the scenario's ``[campaign]`` (robustness cases in parallel, local or on Dask; resumable;
  ``orchestration/campaign.py``) and ``hsv-cosim campaign-plot DIR`` (its plots).
* ``hsv-cosim export-ssp SCENARIO [-o FILE] [--step-size-s 0.01]``: the scenario as an SSP 1.0
  archive for libcosim/ecos (``orchestration/ssp.py``; default FILE ``build/ssp/<stem>.ssp``).

Errors of the model (an untrimmable condition, a state outside the envelope) end the
command with exit status 2 and a one-line message naming the quantity, its value and
the allowed range.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
from pathlib import Path

from fmus.build import FMUS, default_fmu_dir, shared_kernel_cache
from fmus.build import main as build_main
from hsv_components import jit, jsonio
from hsv_components.errors import HsvError
from hsv_components.analysis.model_mismatch import trajectory_mismatch
from hsv_components.physics.params import DISPERSION_MULTIPLIERS, default_parameters
from hsv_components.units import DEG, FT

from orchestration import api
from orchestration.envelope_plot import plot_envelope
from orchestration.master_errors import MasterError, RunStopped
from orchestration.plots import plot_run
from orchestration.results import OutputFolderError, RunFolderError, check_output_dir, comparison_report, load_results
from orchestration.scenario import ScenarioError, load_scenario
from orchestration.shipped import copy_scenarios, describe, resolve_scenario, shipped_dir, shipped_scenarios, \
    unknown_scenario_hint
from orchestration.user_units import thesis_units


def _condition_args(ap: argparse.ArgumentParser) -> None:
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--mach", type=float, help="flight Mach number")
    g.add_argument("--velocity-ft-s", type=float, help="airspeed [ft/s]")
    ap.add_argument("--altitude-ft", type=float, required=True, help="geometric altitude [ft]")
    ap.add_argument("--gamma-deg", type=float, default=0.0, help="flight-path angle [deg] (default 0)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--rigid", action="store_true", help="freeze the bending modes (rigid truth model)")
    ap.add_argument("--multiplier", action="append", default=[], type=_multiplier_arg,
                    metavar="NAME=VALUE", help="a dispersion multiplier of the truth model (repeatable),"
                    " e.g. drag_multiplier=1.1; names: the *_multiplier fields of VehicleParameters")


def _multiplier_arg(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of ``--multiplier`` (argparse type: a bad one is a usage error)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or name not in DISPERSION_MULTIPLIERS:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE with NAME one of"
                                         f" {', '.join(DISPERSION_MULTIPLIERS)}")
    try:
        k = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None
    if not (k > 0.0 and k != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: {name}={k!r} must be a finite number > 0")
    return name, k


def _trim_from_args(args):
    # lazy: the trim loads the numba kernels of the truth model, 0.49 s (measured, -X importtime); only the model commands need it
    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel
    p = default_parameters()
    if args.rigid:
        p = p.replace(flexible=False)
    names = [name for name, _ in args.multiplier]
    twice = sorted({n for n in names if names.count(n) > 1})
    try:
        if twice:
            raise ValueError(f"--multiplier {', '.join(twice)} given more than once")
        p = p.replace(**dict(args.multiplier))
    except ValueError as exc:  # e.g. the combustion efficiency product above 1
        print(f"hsv-cosim {args.command}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    model = TruthModel(p)
    kw = {"mach": args.mach} if args.mach is not None else {"velocity_m_s": args.velocity_ft_s * FT}
    return model, trim(model, altitude_m=args.altitude_ft * FT, gamma_rad=args.gamma_deg * DEG, **kw)


def cmd_trim(args) -> int:
    """``hsv-cosim trim``: the truth-model trim at a condition, as a table or JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The options: ``mach`` or ``velocity_ft_s`` [ft/s], ``altitude_ft`` [ft], ``gamma_deg``
        [deg], ``json``, ``rigid`` and ``multiplier`` (``(name, value)`` pairs).

    Returns
    -------
    int
        Exit status: 0.

    Raises
    ------
    TrimError, OutOfDomainError
        If the condition does not trim or is outside the envelope (``main`` reports it, exit 2).
    SystemExit
        With status 2 for a bad ``--multiplier`` combination.
    """
    _, tr = _trim_from_args(args)
    d = tr.to_dict()
    if args.json:
        print(jsonio.dumps(d, indent=2))
        return 0
    print(f"Truth-model trim at M {d['mach']:.4f}, h {d['altitude_ft']:.1f} ft, gamma {d['gamma_deg']:.4f} deg"
          f" (V {d['velocity_ft_s']:.2f} ft/s, qbar {d['dynamic_pressure_Pa'] / 47.880259:.1f} psf)")
    print(f"  alpha          {d['alpha_deg']:12.6f} deg")
    print(f"  delta_e        {d['elevator_deg']:12.6f} deg")
    print(f"  phi            {d['fuel_air_ratio']:12.6f}")
    for i, e in enumerate(d["eta_m"], 1):
        print(f"  eta{i}           {e:12.6g} m  ({e / FT:.6g} ft)")
    print(f"  cowl lip x     {d['cowl_lip_x_m'] / FT:12.4f} ft   choking Tt3/Tt* {d['choking_ratio']:.4f}")
    print("  residuals (state derivatives):")
    for k, v in d["residual"].items():
        print(f"    {k:24s} {v: .3e}")
    print(f"  {d['evaluations']} model evaluations, {d['wall_time_s'] * 1e3:.1f} ms")
    return 0


def cmd_linearize(args) -> int:
    """``hsv-cosim linearize``: trim, then the poles and transmission zeros, as text or JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The options: ``mach`` or ``velocity_ft_s`` [ft/s], ``altitude_ft`` [ft], ``gamma_deg``
        [deg], ``json``, ``rigid`` and ``multiplier`` (``(name, value)`` pairs).

    Returns
    -------
    int
        Exit status: 0.

    Raises
    ------
    TrimError, OutOfDomainError
        If the condition does not trim or is outside the envelope (``main`` reports it, exit 2).
    SystemExit
        With status 2 for a bad ``--multiplier`` combination.
    """
    # lazy: linearize loads the numba kernels of the truth model, 0.39 s (measured); only this command needs it
    from hsv_components.operating_points.linearize import linearize
    model, tr = _trim_from_args(args)
    lin = linearize(model, tr)
    if args.json:
        d = lin.to_dict()
        print(jsonio.dumps(d, indent=2))
        return 0
    fmt = lambda z: f"{z.real:+.5g}{z.imag:+.5g}j" if abs(z.imag) > 1e-12 else f"{z.real:+.5g}"  # noqa: E731
    cls = lin.classify()
    d = tr.to_dict()
    print(f"Linearization at M {d['mach']:.4f}, h {d['altitude_ft']:.1f} ft: alpha {d['alpha_deg']:.4f} deg,"
          f" delta_e {d['elevator_deg']:.4f} deg, phi {d['fuel_air_ratio']:.4f}")
    print("  poles (full model):          " + ", ".join(fmt(z) for z in lin.poles))
    print("  zeros (de, phi) -> (M, gamma): " + ", ".join(fmt(z) for z in lin.zeros_mach_gamma))
    print("  zeros de -> gamma:           " + ", ".join(fmt(z) for z in lin.zeros_elevator_gamma))
    print("  rigid poles:                 " + ", ".join(fmt(z) for z in lin.rigid_poles))
    print("  rigid zeros de -> gamma:     " + ", ".join(fmt(z) for z in lin.rigid_zeros_elevator_gamma))
    print(f"  short period (real) {cls['short_period_rad_s']}, RHP zero de->gamma {cls['rhp_zero_elevator_gamma_rad_s']}")
    if lin.one_sided:
        print("  one-sided differences (on the edge of the model's domain): "
              + ", ".join(f"{k} {v}" for k, v in lin.one_sided.items()))
    return 0


def _refuse_overwrite(args, shipped: str) -> bool:
    """True (after a one-line message) when ``--write`` would overwrite shipped data without
    ``--force``."""
    if args.write and not args.force:
        print(f"hsv-cosim {args.command}: --write overwrites the shipped {shipped}, which the models"
              " load; add --force to do so (or compare first without --write)", file=sys.stderr)
        return True
    return False


def cmd_envelope(args) -> int:
    """``hsv-cosim envelope``: compute the trimmable envelope, print it, optionally write it.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``json``, ``output`` (folder for ``envelope.json`` and ``envelope.png``),
        ``write`` (the shipped table) and ``force``.

    Returns
    -------
    int
        Exit status: 0, or 2 when ``--write`` lacks ``--force``.
    """
    # lazy: the envelope loads the numba kernels of the truth model, 0.38 s (measured); only the envelope commands need it
    from hsv_components.operating_points.envelope import trim_envelope, write_envelope
    if _refuse_overwrite(args, "table hsv_components/data/envelope.json"):
        return 2
    emap = trim_envelope()
    written = []
    if args.write:
        written.append(write_envelope(emap=emap))
    if args.output:
        out = Path(args.output)
        written.append(write_envelope(out / "envelope.json", emap))
        written.append(plot_envelope(emap, out / "envelope.png"))
    if args.json:
        print(emap.to_json())
    else:
        print_envelope_table(emap)
    for path in written:
        print(f"written: {path}", file=sys.stderr)
    return 0


def print_envelope_table(emap) -> None:
    """The per-Mach limits of an :class:`~hsv_components.operating_points.envelope.EnvelopeMap` (altitudes in ft).

    Parameters
    ----------
    emap : EnvelopeMap
        The map; it is compared with the shipped table when there is one.
    """
    # lazy: the envelope loads the numba kernels of the truth model, 0.38 s (measured); only the envelope commands need it
    from hsv_components.operating_points.envelope import load_envelope
    margins = [m for m in emap.phi_margins if m > 0.0]

    def ft(h):
        return "-" if h is None else f"{h / FT:,.0f}"

    print(f"Trimmable envelope of the truth model, level flight ({len(emap.machs)} Machs x"
          f" {len(emap.altitudes_m)} altitudes, {emap.altitudes_ft[0]:,.0f}-{emap.altitudes_ft[-1]:,.0f} ft;"
          f" {emap.trims} trims in {emap.wall_time_s:.1f} s; parameters '{emap.parameters_label}')")
    print(f"  ceiling at margin m: the highest altitude with trim phi <= phi_available - m, where"
          f" phi_available = min({emap.phi_max:g}, the phi that chokes the combustor)")
    head = "".join(f" {'m=' + format(m, 'g'):>9s}" for m in margins)
    print(f"  {'Mach':>5s} {'lowest ft':>9s} {'highest ft':>10s}  {'limit above':21s}{head}"
          f"  {'phi_avail':>9s} {'full-throttle':>14s}")
    print(f"  {'':5s} {'(trim)':>9s} {'(trim)':>10s}  {'':21s}{'ceiling ft':>{len(head)}s}"
          f"  {'(at top)':>9s} {'choking margin':>14s}")
    for i, lim in enumerate(emap.limits):
        at = {round(c.phi_margin, 12): c for c in lim.ceilings}
        cells = "".join(f" {ft(at[round(m, 12)].altitude_m) if round(m, 12) in at else '-':>9s}"
                        for m in margins)
        top = f"{lim.ceilings[0].phi_available:.4f}" if lim.ceilings else "-"
        chk = [pt.full_throttle_choking_margin for pt in emap.points[i] if pt.trimmed]
        worst = f"{min(chk):+.4f}" if chk else "-"
        print(f"  {lim.mach:5.2f} {ft(lim.floor_altitude_m):>9s} {ft(lim.max_trim_altitude_m):>10s}  "
              f"{lim.limit_above or '-':21s}{cells}  {top:>9s} {worst:>14s}")
    print("  full-throttle choking margin: the smallest 1 - Tt3/Tt* at phi = 1.1 with the trim alpha"
          " and elevator over the trimmed altitudes (< 0: full throttle chokes)")
    try:
        shipped = load_envelope()
    except FileNotFoundError:
        print("  no shipped table hsv_components/data/envelope.json: write it with --write")
        return
    pairs = [(a, b) for la, lb in zip(emap.limits, shipped.limits) for a, b in zip(la.ceilings, lb.ceilings)]
    if (shipped.machs == emap.machs and shipped.parameters_sha256 == emap.parameters_sha256
            and len(pairs) == sum(len(la.ceilings) for la in emap.limits)):
        worst = max(abs(a.altitude_m - b.altitude_m) for a, b in pairs)
        print(f"  the shipped table hsv_components/data/envelope.json agrees to {worst:.3g} m")
    else:
        print("  the shipped table hsv_components/data/envelope.json is of another grid or parameter"
              " set: regenerate it with 'hsv-cosim envelope --write'")


def cmd_calibrate(args) -> int:
    """``hsv-cosim calibrate``: fit the uncertain truth-model parameters to the thesis trims.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``write``, ``force`` and ``verbose``.

    Returns
    -------
    int
        Exit status of :func:`orchestration.tools.calibrate.main`, or 2 when ``--write`` lacks
        ``--force``.
    """
    # lazy: the calibration loads the numba kernels of the truth model, 0.37 s (measured); only this command needs it
    from orchestration.tools import calibrate
    if _refuse_overwrite(args, "calibration hsv_components/data/calibration.json"):
        return 2
    return calibrate.main((["--write"] if args.write else []) + (["--verbose"] if args.verbose else []))


def cmd_cdm_fit(args) -> int:
    """``hsv-cosim cdm-fit``: fit the control design model to the truth model.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``write`` and ``force``.

    Returns
    -------
    int
        Exit status of :func:`orchestration.tools.cdm_fit.main`, or 2 when ``--write`` lacks
        ``--force``.
    """
    # lazy: the CDM fit loads the numba kernels of the truth model, 0.42 s (measured); only the CDM commands need it
    from orchestration.tools import cdm_fit
    if _refuse_overwrite(args, "coefficients hsv_components/data/cdm_coefficients.json"):
        return 2
    return cdm_fit.main(["--write"] if args.write else [])


def cmd_cdm_validate(args) -> int:
    """``hsv-cosim cdm-validate``: thesis Table 2.4, the CDM against the truth model.

    Parameters
    ----------
    args : argparse.Namespace
        The option ``json``.

    Returns
    -------
    int
        Exit status of :func:`orchestration.tools.cdm_fit.validate_main`.
    """
    # lazy: the CDM fit loads the numba kernels of the truth model, 0.42 s (measured); only the CDM commands need it
    from orchestration.tools import cdm_fit
    return cdm_fit.validate_main(["--json"] if args.json else [])


def cmd_model_mismatch(args) -> int:
    """The design model against the truth model along the thesis scenario (both laws).

    Parameters
    ----------
    args : argparse.Namespace
        The options ``json`` and ``interval_s`` (sample interval [s]).

    Returns
    -------
    int
        Exit status: 0.
    """
    # lazy: the reference loads the numba kernels of the truth model, 0.44 s (measured); only this command needs it
    from hsv_components.analysis import reference as ref
    out = {}
    for name, limit_aware in (("limit_aware", True), ("thesis_law", False)):
        case = ref.thesis_mach_tracking("exact", output_interval_s=args.interval_s, limit_aware=limit_aware)
        res = ref.simulate(case)
        out[name] = {"stop_reason": res.stop_reason, **trajectory_mismatch(res).to_dict()}
    if args.json:
        print(json.dumps(out, indent=2, allow_nan=False))
        return 0
    print("truth model - design model along thesis_mach_tracking (reference, exact variant), per sample")
    for name, rep in out.items():
        for part, title in (("truth_minus_cdm", "truth - CDM"),
                            ("truth_minus_cdm_plus_estimate", "truth - (CDM + observer estimate)")):
            if rep[part] is None:
                continue
            print(f"  {name:11s} {title}:")
            for ch, st in rep[part].items():
                print(f"    {ch:16s} rms {st['rms']:10.3g}  p95 {st['p95_abs']:10.3g}  max {st['max_abs']:10.3g}"
                      f"  mean {st['mean']:+10.3g}  [{rep['units'][ch]}]")
    return 0


def cmd_compare_laws(args) -> int:
    """The thesis scenario with the thesis's law and with the limit-aware law.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``output`` (folder for the table, JSON and figure) and ``json``.

    Returns
    -------
    int
        Exit status: 0.
    """
    # lazy: the law comparison loads the numba kernels of the truth model, 0.46 s (measured); only this command needs it
    from orchestration.law_comparison import compare_laws, table_lines, write_comparison
    if args.output:
        metrics = write_comparison(Path(args.output))
    else:
        metrics, _ = compare_laws()
    if args.json:
        print(json.dumps(metrics, indent=2, allow_nan=False))
    else:
        print("\n".join(table_lines(metrics)))
        if args.output:
            print(f"table, JSON and figure in {args.output}")
    return 0


def cmd_report(args) -> int:
    """``hsv-cosim report``: the truth model's standard study with plots.

    Parameters
    ----------
    args : argparse.Namespace
        The option ``output`` (folder).

    Returns
    -------
    int
        Exit status: 0.
    """
    # lazy: the report loads the numba kernels of the truth model, 0.45 s (measured); only this command needs it
    from orchestration.report import run_report
    run_report(Path(args.output))
    return 0


def cmd_reference_thesis(args) -> int:
    """``hsv-cosim reference-thesis``: the thesis scenario through the monolithic reference.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``output`` (folder), ``variant`` (``exact`` or ``thesis``), ``no_check``
        (skip the second integrator) and ``law`` (``limit_aware`` or ``thesis``).

    Returns
    -------
    int
        Exit status: 0.
    """
    # lazy: the reference loads the numba kernels of the truth model, 0.44 s (measured); only this command needs it
    from orchestration.reference_run import run_thesis_reference
    run_thesis_reference(Path(args.output), variant=args.variant, check=not args.no_check,
                         limit_aware=args.law == "limit_aware")
    return 0


def cmd_scenarios(args) -> int:
    """``hsv-cosim scenarios``: list the shipped scenarios, or copy them into a folder.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``copy`` (folder, or None to list) and ``force``.

    Returns
    -------
    int
        Exit status: 0, or 2 when the copy fails.
    """
    if args.copy:
        try:
            copied = copy_scenarios(args.copy, force=args.force)
        except FileExistsError as exc:
            text = (f"{args.copy} is a file; give a folder to copy the scenarios into"
                    if Path(args.copy).is_file() else str(exc))
            print(f"hsv-cosim scenarios: {text}", file=sys.stderr)
            return 2
        except OSError as exc:
            print(f"hsv-cosim scenarios: cannot copy into {args.copy}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        print(f"copied {len(copied)} scenarios into {args.copy}")
        return 0
    found = shipped_scenarios()
    width = max(map(len, found), default=0)
    for name, path in found.items():
        print(f"{name:{width}s}  {describe(path)}")
    print(f"({len(found)} scenarios in {shipped_dir()}; run one with: hsv-cosim run NAME)")
    return 0


def cmd_build_fmus(args) -> int:
    """``hsv-cosim build-fmus``: build the FMUs.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``output`` (folder) and ``force``.

    Returns
    -------
    int
        Exit status of the FMU build.
    """
    return build_main((["-o", args.output] if args.output else []) + (["--force"] if args.force else []))


def cmd_run(args) -> int:
    """``hsv-cosim run``: co-simulate a scenario with the FMUs and print the summary.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``scenario`` (path), ``output`` (folder), ``fmu_dir`` and ``quiet``.

    Returns
    -------
    int
        Exit status: 0 completed, 1 internal error (recorded), 3 stopped or a result not
        written, 130 interrupted.

    Raises
    ------
    ValueError
        A set-up problem (e.g. :class:`ScenarioError`), reported by ``main`` (exit 2).
    KeyboardInterrupt
        Ctrl-C before the loop.
    """
    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else None
    try:
        run = api.run_scenario(args.scenario, Path(args.output), fmu_dir=fmu_dir, progress=not args.quiet)
    except RunStopped as exc:  # initialization failed (recorded in the metadata)
        print(f"STOPPED: {exc.reason}")
        print(f"  nothing was run; the reason is in {Path(args.output) / 'metadata.json'}")
        return 3
    except (ValueError, KeyboardInterrupt):
        raise  # main() reports a set-up problem (exit 2) or an interrupt (130)
    except Exception as exc:  # an internal error: recorded with its traceback, one line here
        print(f"hsv-cosim run: internal error: {type(exc).__name__}: {exc} (the traceback is in "
              f"{Path(args.output) / 'metadata.json'}; the rows computed are kept)", file=sys.stderr)
        return 1
    res = run.record
    sc, _ = load_scenario(args.scenario)
    st = res.statistics.raw
    print(f"{'completed' if res.completed else 'INTERRUPTED' if res.interrupted else 'STOPPED'}: {res.stop_reason}")
    factor = f", {res.real_time_factor:.1f}x real time" if st["wall_time_s"] > 0 else ""
    h_range = (f"h in [{st['smallest_step_s']:.3g}, {st['largest_step_s']:.3g}] s"
               if st["smallest_step_s"] is not None else "no step accepted")
    print(f"  {st['accepted_steps']} accepted, {st['rejected_steps']} rejected steps; {h_range};"
          f" loop {st['wall_time_s']:.2f} s{factor} (master {st['master_time_s']:.2f} s); results in {res.out_dir}")
    h_min = getattr(sc.master, "h_min_s", None) if sc.master.mode != "fixed" else None
    if h_min is not None and st["smallest_step_s"] is not None and st["smallest_step_s"] < h_min:
        print(f"  (steps below h_min_s = {h_min:g} s are the ones shortened to land on an output or"
              " event time)")
    for p in res.problems:
        print(f"  not written: {p}")
    # lazy: the limit report loads the controller's numba kernels, 0.50 s (measured); only a finished run needs it
    from orchestration.limits_report import limits_lines
    for line in limits_lines(res.metadata.get("limits", {})):
        print(f"  {line}")
    if res.interrupted:
        print(f"hsv-cosim run: interrupted by the user; the rows computed are in {res.out_dir}", file=sys.stderr)
        return 130
    return 0 if res.completed and not res.problems else 3


def cmd_validate(args) -> int:
    """``hsv-cosim validate``: check a scenario (schema, FMUs, initial conditions, campaign).

    Parameters
    ----------
    args : argparse.Namespace
        The options ``scenario`` (path), ``schema_only`` and ``fmu_dir``.

    Returns
    -------
    int
        Exit status: 0.

    Raises
    ------
    ScenarioError
        Every problem found (``main`` prints them, exit 2).
    CampaignError
        For a campaign whose case scenario does not round-trip.
    """
    # lazy: the composition root (fmpy, the FMU build, the envelope's numba kernels) costs 0.48 s (measured); only validate needs it here
    from orchestration.composition import validate_scenario
    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else None
    sc, digest = validate_scenario(args.scenario, fmu_dir, schema_only=args.schema_only)
    if sc.campaign is not None and not args.schema_only:  # dispersions and criteria against the FMUs
        # lazy: the campaign (the run, fmpy, scipy, the numba kernels) costs 0.58 s (measured); only a campaign scenario needs it
        from orchestration.campaign import prepare
        prepare(args.scenario, fmu_dir=fmu_dir)
    what = "schema only" if args.schema_only else "against the FMUs' model descriptions"
    print(f"{args.scenario}: valid ({what}; {len(sc.components)} components, {len(sc.connections)} connections, "
          f"{len(sc.events)} event{'' if len(sc.events) == 1 else 's'}; sha256 {digest[:16]})")
    return 0


def cmd_export_ssp(args) -> int:
    """``hsv-cosim export-ssp``: export a scenario as an SSP 1.0 archive.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``scenario`` (path), ``output`` (the ``.ssp`` file; default
        ``build/ssp/<stem>.ssp``), ``step_size_s`` [s] and ``fmu_dir``.

    Returns
    -------
    int
        Exit status: 0, or 2 for a bad output name or a scenario that cannot be exported.

    Raises
    ------
    ScenarioError
        For the scenario's problems (``main`` reports them, exit 2).
    """
    # lazy: the SSP export (fmpy, the trims' numba kernels) costs 0.57 s (measured); only export-ssp needs it
    from orchestration.ssp import ssp_content, write_ssp
    out = Path(args.output) if args.output else Path("build") / "ssp" / (Path(args.scenario).stem + ".ssp")
    if out.suffix != ".ssp" or out.is_dir():
        what = "is a folder" if out.is_dir() else f"has the extension {out.suffix or '(none)'!r}"
        print(f"hsv-cosim export-ssp: -o {out} {what}: give the archive's file name, ending in .ssp"
              " (e.g. -o build/ssp/trim_hold.ssp)", file=sys.stderr)
        return 2
    try:
        content = ssp_content(args.scenario, fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None,
                              step_size_s=args.step_size_s)
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise  # main() reports it
        print(f"hsv-cosim export-ssp: error: {exc}", file=sys.stderr)
        return 2
    path = write_ssp(content, out)
    print(f"{path}: SSP 1.0, {len(content.resources)} FMU(s), OSP fixed-step algorithm at "
          f"{args.step_size_s:g} s (Jacobi), parameter set 'scenario'")
    for link in content.initial_links:
        print(f"  initial link {link.source} -> {link.target} = {link.value!r} ({link.how})")
    for text in content.dropped_events:
        print(f"  warning: event not exported (SSP has no events): {text}", file=sys.stderr)
    return 0


def cmd_plot(args) -> int:
    """``hsv-cosim plot``: plots in the thesis's units from a run or reference folder.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``run_dir`` and ``output`` (default ``RUN_DIR/plots``).

    Returns
    -------
    int
        Exit status: 0, or 3 when there are no rows to plot.

    Raises
    ------
    RunFolderError
        For a folder that is not a run folder (``main`` reports it, exit 2).
    """
    written = plot_run(Path(args.run_dir), Path(args.output) if args.output else None)
    for path in written:
        print(path)
    if not written:
        print(f"hsv-cosim plot: {args.run_dir}: no rows to plot", file=sys.stderr)
        return 3
    return 0


def cmd_compare(args) -> int:
    """``hsv-cosim compare``: the largest deviation per common column of two run folders.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``run_a``, ``run_b`` (folders) and ``json``.

    Returns
    -------
    int
        Exit status: 0, or 3 with no common column or different time ranges.

    Raises
    ------
    RunFolderError
        For a folder that is not a run folder (``main`` reports it, exit 2).
    """
    a, meta_a = load_results(Path(args.run_a))
    b, meta_b = load_results(Path(args.run_b))
    rep = comparison_report(a, meta_a, b, meta_b)
    rows, ra, rb, rc = rep["columns"], *(rep["time_range_s"][k] for k in ("a", "b", "common"))

    def span(r):
        return "no rows" if r is None else f"[{r[0]:.9g}, {r[1]:.9g}] s"

    status = 0
    if not rows:
        print(f"hsv-cosim compare: no common column on a common time range ({args.run_a}: {span(ra)}, "
              f"{sorted(set(a) - {'time_s'})[:5]}...; {args.run_b}: {span(rb)}, "
              f"{sorted(set(b) - {'time_s'})[:5]}...)", file=sys.stderr)
        status = 3
    elif rep["ranges_differ"]:
        print(f"hsv-cosim compare: the time ranges differ: {args.run_a} {span(ra)}, {args.run_b} {span(rb)}; "
              f"compared on the common range {span(rc)} only", file=sys.stderr)
        for key, run in (("a", args.run_a), ("b", args.run_b)):
            if rep["completed"][key] is False:
                print(f"  {run} did not complete: {rep['stop_reason'][key]}", file=sys.stderr)
        status = 3
    if args.json:
        print(jsonio.dumps(rep, indent=2))
        return status
    if rows:
        print(f"largest |{args.run_a} - {args.run_b}| per common column ({len(rows)} columns, on the first's "
              f"times in {span(rc)})")
        width = max(len(r["column"]) for r in rows)
        for r in rows:
            extra = f"  = {r['max_abs_diff_thesis_units']:.4g} {r['thesis_unit']}" if r["thesis_unit"] else ""
            print(f"  {r['column']:{width}s}  {r['max_abs_diff']:12.4e}  at t = {r['at_time_s']:.6g} s{extra}")
    return status


def cmd_reference(args) -> int:
    """``hsv-cosim reference``: a scenario's commands through the monolithic reference.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``scenario`` (path), ``output`` (folder) and ``method`` (integrator).

    Returns
    -------
    int
        Exit status: 0 completed, 3 stopped, 130 interrupted.
    """
    res = api.run_reference(args.scenario, Path(args.output), method=args.method).record
    if res.interrupted:
        print(f"hsv-cosim reference: {res.stop_reason}; the metadata is in {res.out_dir}", file=sys.stderr)
        return 130
    ref_meta = res.metadata["reference"]
    print(f"{'completed' if res.completed else 'STOPPED'}: {res.stop_reason}")
    print(f"  reference ({ref_meta['method']}, rtol {ref_meta['rtol']:g}): {ref_meta['rhs_evaluations']} "
          f"right-hand-side evaluations, {ref_meta['wall_time_s']:.1f} s; results in {res.out_dir}")
    if res.metadata["columns_not_available"]:
        print(f"  not available in the reference: {res.metadata['columns_not_available']}")
    return 0 if res.completed else 3


def cmd_campaign(args) -> int:
    """``hsv-cosim campaign``: run a scenario's robustness campaign and print the summary.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``scenario`` (path), ``output`` (folder, default
        ``results/<scenario stem>``), ``workers``, ``scheduler``, ``cases``, ``restart``,
        ``fmu_dir``, ``no_plots`` and ``quiet``.

    Returns
    -------
    int
        Exit status: 0 done, 2 a campaign error, 3 interrupted.
    """
    # lazy: the campaign (the run, fmpy, scipy, the numba kernels) costs 0.58 s (measured); only this command needs it
    from orchestration.campaign import CampaignError, run_campaign
    try:
        out = Path(args.output) if args.output else Path("results") / Path(args.scenario).stem
        res = run_campaign(args.scenario, out, workers=args.workers, scheduler=args.scheduler,
                           cases=args.cases, restart=args.restart,
                           fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None, progress=not args.quiet,
                           plots=not args.no_plots)
    except CampaignError as exc:
        print(f"hsv-cosim campaign: error: {exc}", file=sys.stderr)
        return 2
    s = res.summary
    rate = f"{100.0 * s['pass_rate']:.1f} %" if res.done else "-"
    print(f"{'INTERRUPTED' if res.interrupted else 'done'}: {res.done}/{res.total} cases, {res.passed} passed "
          f"({rate}), {res.failed} failed, {res.errors} errors; {res.ran_now} run now in {res.wall_time_s:.1f} s "
          f"({res.cases_per_min:.2f} cases/min); results in {res.out_dir}")
    for name, c in s["criteria"].items():
        print(f"  {name}: {c['passed']}/{c['evaluated']} passed")
    if s["error_cases"]:
        print(f"  errors in cases {s['error_cases'][:20]} (see the error column of cases.csv)")
    return 3 if res.interrupted else 0


def cmd_campaign_plot(args) -> int:
    """``hsv-cosim campaign-plot``: the plots of a campaign folder.

    Parameters
    ----------
    args : argparse.Namespace
        The options ``campaign_dir`` and ``output`` (default ``CAMPAIGN_DIR/plots``).

    Returns
    -------
    int
        Exit status: 0, or 3 when no case has finished.

    Raises
    ------
    RunFolderError
        If the folder is not a campaign folder (``main`` reports it, exit 2).
    """
    # lazy: the campaign plots (scipy through the campaign store) cost 0.12 s (measured); only this command needs it
    from orchestration.campaign_plots import plot_campaign
    folder = Path(args.campaign_dir)
    if not (folder / "cases.jsonl").is_file() and not (folder / "plan.json").is_file():
        what = ("does not exist" if not folder.exists() else "is a file" if not folder.is_dir()
                else "has no plan.json or cases.jsonl")
        raise RunFolderError(f"{folder} {what}: not a campaign folder (give the -o DIR of"
                             " hsv-cosim campaign)")
    written = plot_campaign(Path(args.campaign_dir), Path(args.output) if args.output else None)
    for path in written:
        print(path)
    if not written:
        print(f"hsv-cosim campaign-plot: {args.campaign_dir}: no finished case to plot", file=sys.stderr)
        return 3
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hsv-cosim", description="hsv-cosim: hypersonic vehicle co-simulation")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("trim", help="trim the truth model at (Mach or V, h, gamma)")
    _condition_args(p)
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("linearize", help="trim, linearize, poles and transmission zeros")
    _condition_args(p)
    p.set_defaults(func=cmd_linearize)
    p = sub.add_parser("envelope", help="the trimmable envelope: trims over M x h, the highest trimmable"
                       " altitude and the ceiling (thrust reserve) per Mach",
                       description="Trim the truth model in level flight on M 8-12 (step 0.25) x"
                       " 85,000-135,000 ft (step 2,500 ft) and refine per Mach the highest trimmable"
                       " altitude and the ceiling at the phi margins 0.05-0.2 (hsv_components/operating_points/envelope/).")
    p.add_argument("--json", action="store_true",
                   help="print the full map as strict JSON (null for a missing value) instead of the table")
    p.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="also write DIR/envelope.json and the figure DIR/envelope.png")
    p.add_argument("--write", action="store_true",
                   help="rewrite the shipped table hsv_components/data/envelope.json (with --force)")
    p.add_argument("--force", action="store_true", help="with --write: overwrite the shipped table")
    p.set_defaults(func=cmd_envelope)
    p = sub.add_parser("calibrate", help="fit the uncertain truth-model parameters to the thesis trims")
    p.add_argument("--write", action="store_true",
                   help="rewrite the shipped calibration hsv_components/data/calibration.json (with --force)")
    p.add_argument("--force", action="store_true", help="with --write: overwrite the shipped calibration")
    p.add_argument("--verbose", action="store_true", help="print every iteration of the fit")
    p.set_defaults(func=cmd_calibrate)
    p = sub.add_parser("cdm-fit", help="fit the control design model to the truth model")
    p.add_argument("--write", action="store_true",
                   help="rewrite the shipped coefficients hsv_components/data/cdm_coefficients.json (with --force)")
    p.add_argument("--force", action="store_true", help="with --write: overwrite the shipped coefficients")
    p.set_defaults(func=cmd_cdm_fit)
    p = sub.add_parser("cdm-validate", help="thesis Table 2.4: CDM vs truth model at 99 trims")
    p.add_argument("--json", action="store_true", help="print strict JSON instead of the table")
    p.set_defaults(func=cmd_cdm_validate)
    p = sub.add_parser("model-mismatch", help="the design model's M_dot, gamma_dot, Q_dot against the truth model"
                       " along the thesis scenario, and what is left after the observer's estimate")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--interval-s", type=float, default=1.0, help="sample interval of the comparison [s] (default 1)")
    p.set_defaults(func=cmd_model_mismatch)
    p = sub.add_parser("compare-laws", help="the thesis scenario through the reference with the thesis's law and"
                       " with the limit-aware law: a table and a figure")
    p.add_argument("-o", "--output", help="folder for law_comparison.{json,md,png}")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=cmd_compare_laws)
    p = sub.add_parser("run", help="co-simulate a scenario file with the FMUs (results, metadata)")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", default="results/run", metavar="DIR",
                   help="output folder: results CSV/.npz, metadata.json (default %(default)s)")
    p.add_argument("--fmu-dir", default=None, help="where the FMUs are built and cached")
    p.add_argument("--quiet", action="store_true", help="no progress bar or set-up lines (the summary is printed)")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("validate", help="validate a scenario file: the schema, the plants' initial conditions and"
                       " (unless --schema-only) the FMUs' model descriptions (built-in FMUs built if needed)")
    p.add_argument("scenario")
    p.add_argument("--schema-only", action="store_true",
                   help="skip the check against the FMUs (no FMU is built or read)")
    p.add_argument("--with-fmus", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for scripts
    p.add_argument("--fmu-dir", default=None, help="where the FMUs are built and cached")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("reference-thesis",
                       help="the thesis's Mach-tracking scenario as one ODE (the reference), with plots")
    p.add_argument("-o", "--output", default="results/reference", help="output folder")
    p.add_argument("--variant", choices=("exact", "thesis"), default="exact",
                   help="the IMC law's algebra: exact (default) or the thesis's small-angle fits")
    p.add_argument("--no-check", action="store_true", help="skip the second integrator")
    p.add_argument("--law", choices=("limit_aware", "thesis"), default="limit_aware",
                   help="the controller: the limit-aware IMC (default, as the controller FMU) or the thesis's law alone")
    p.set_defaults(func=cmd_reference_thesis)
    p = sub.add_parser("report", help="the truth model's standard study with plots")
    p.add_argument("-o", "--output", default="results/report", help="output folder")
    p.set_defaults(func=cmd_report)
    p = sub.add_parser("export-ssp", help="export a scenario as an SSP 1.0 archive (libcosim, ecos)")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", default=None,
                   help="the .ssp file (default build/ssp/<scenario file stem>.ssp)")
    p.add_argument("--step-size-s", type=float, default=0.01,
                   help="base step of the OSP fixed-step algorithm [s] (default 0.01)")
    p.add_argument("--fmu-dir", default=None, help="where the FMUs are built and cached")
    p.set_defaults(func=cmd_export_ssp)
    p = sub.add_parser("build-fmus", help=f"build the {len(FMUS)} FMUs"
                       f" ({', '.join(s.model_identifier for s in FMUS)}) into the FMU cache or a folder")
    p.add_argument("-o", "--output", default=None,
                   help=f"destination folder (default: the per-user FMU cache, {default_fmu_dir()},"
                        " which every command uses; $HSV_COSIM_FMU_DIR overrides it)")
    p.add_argument("--force", action="store_true", help="rebuild even if the source hash is unchanged")
    p.set_defaults(func=cmd_build_fmus)
    p = sub.add_parser("scenarios", help="list the shipped scenarios (run one by its name:"
                       " hsv-cosim run thesis_mach_tracking); --copy DIR copies them out to edit")
    p.add_argument("--copy", metavar="DIR", default=None, help="copy every shipped scenario into DIR")
    p.add_argument("--force", action="store_true", help="with --copy: overwrite files that exist")
    p.set_defaults(func=cmd_scenarios)
    p = sub.add_parser("plot", help="plots in the thesis's units from a run (or reference) folder")
    p.add_argument("run_dir")
    p.add_argument("-o", "--output", default=None, help="output folder (default RUN_DIR/plots)")
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser("compare", help="largest deviations per common column of two run folders")
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--json", action="store_true", help="print the deviations as strict JSON")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser("reference",
                       help="a scenario's commands through the monolithic reference, in the run result format")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", default="results/reference_run", help="output folder")
    p.add_argument("--method", default="dopri54", help="the reference's integrator: dopri54 (the plants' Dormand-Prince 5(4), default) or tsit54, or a scipy solve_ivp method (DOP853, Radau, LSODA, BDF, RK45) as a cross-check")
    p.set_defaults(func=cmd_reference)
    p = sub.add_parser("campaign", help="a robustness campaign: the scenario's [campaign] cases in parallel "
                       "(resumes an interrupted one)")
    p.add_argument("scenario")
    p.add_argument("-o", "--output", default=None, help="campaign folder (default results/<scenario stem>)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the CPU count)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a Dask distributed scheduler (tcp://host:8786): run the cases there")
    p.add_argument("--cases", type=int, default=None, help="run only the first N cases of the plan")
    p.add_argument("--restart", action="store_true", help="delete the folder's campaign results and start over")
    p.add_argument("--fmu-dir", default=None, help="where the FMUs are built and cached")
    p.add_argument("--no-plots", action="store_true", help="no plots at the end (hsv-cosim campaign-plot DIR)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or set-up lines (the summary is printed)")
    p.set_defaults(func=cmd_campaign)
    p = sub.add_parser("campaign-plot", help="plots of a campaign folder (percentile bands, histograms, pass rates)")
    p.add_argument("campaign_dir")
    p.add_argument("-o", "--output", default=None, help="output folder (default CAMPAIGN_DIR/plots)")
    p.set_defaults(func=cmd_campaign_plot)
    return ap


#: the commands whose -o is a folder, checked before any work
_OUTPUT_FOLDER_COMMANDS = frozenset({"run", "reference", "campaign", "report", "reference-thesis",
                                     "envelope", "compare-laws", "build-fmus", "plot", "campaign-plot"})


#: commands that run the model kernels in this process and say so when they compile them
#: (``run`` says it in its progress output, orchestration.progress.setup_step)
_KERNEL_COMMANDS = frozenset({"trim", "linearize", "calibrate", "cdm-fit", "cdm-validate", "envelope",
                              "compare-laws", "model-mismatch", "report", "reference-thesis",
                              "reference", "validate"})


@contextlib.contextmanager
def _kernel_notice(command: str):
    """The kernels compiled at the FMU build (``<default FMU folder>/.kernel_cache``) as a
    read-only kernel cache, then on stderr, when (and only when) the command compiles the model
    kernels, a line as the compilation starts and one with its time at the end.  Only on a
    terminal: a log or a pipe gets the command's own lines only (``run`` says it in its
    progress output everywhere)."""
    if command not in _KERNEL_COMMANDS:
        yield
        return
    if jit.JIT_ENABLED:
        jit.add_kernel_cache_dir(shared_kernel_cache(default_fmu_dir()))
    if not jit.JIT_ENABLED or not getattr(sys.stderr, "isatty", lambda: False)():
        yield
        return
    before = jit.compile_stats()
    started: list[bool] = []

    def announce() -> None:
        if not started:
            started.append(True)
            print(f"hsv-cosim {command}: compiling the model kernels (first use, cached afterwards)…",
                  file=sys.stderr, flush=True)
    remove = jit.on_compile(announce)
    try:
        yield
    finally:
        remove()
        after = jit.compile_stats()
        if after.count > before.count:
            print(f"hsv-cosim {command}: compiled the model kernels in {after.seconds - before.seconds:.1f} s",
                  file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run one command.  Exit status: 0 done; 2 a mistake of the user (the scenario, a model
    condition, an output folder that cannot be written, a folder that is not a run folder), one
    line per problem naming the file, the key, the value and what is allowed; 3 a run or a
    comparison that did not reach its end (the reason is printed and recorded); 130 Ctrl-C.

    Parameters
    ----------
    argv : list of str, optional
        The command line without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    args = build_parser().parse_args(argv)
    if isinstance(getattr(args, "scenario", None), str):  # a path, or a shipped scenario's name
        resolved = resolve_scenario(args.scenario)
        if not resolved.exists():
            print(f"hsv-cosim {args.command}: {unknown_scenario_hint(args.scenario)}", file=sys.stderr)
            return 2
        args.scenario = str(resolved)
    try:
        if isinstance(getattr(args, "scenario", None), str):
            load_scenario(args.scenario)  # the file's own mistakes first (cheap), before any folder is made
        if args.command in _OUTPUT_FOLDER_COMMANDS and getattr(args, "output", None):
            check_output_dir(args.output)  # a file there, or a folder that cannot be made: exit 2 now
        with _kernel_notice(args.command):
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"hsv-cosim {args.command}: interrupted by the user (Ctrl-C)", file=sys.stderr)
        return 130
    except HsvError as exc:  # a model error: in the command line's ft and deg, SI in brackets
        print(f"hsv-cosim {args.command}: error: {thesis_units(str(exc))}", file=sys.stderr)
        return 2
    except ScenarioError as exc:
        for line in exc.lines():
            print(f"hsv-cosim {args.command}: {line}", file=sys.stderr)
        return 2
    except (MasterError, OutputFolderError, RunFolderError) as exc:
        print(f"hsv-cosim {args.command}: {exc}", file=sys.stderr)
        return 2


def entry() -> None:
    """The console script: :func:`main`, then exit with its status.  Once a run has been
    interrupted (130), a further Ctrl-C while the process winds down is ignored: the record is
    written, and the status stays 130 rather than the signal's."""
    try:
        code = main()
    except KeyboardInterrupt:  # a second Ctrl-C while the first one was being reported
        print("hsv-cosim: interrupted by the user (Ctrl-C)", file=sys.stderr)
        code = 130
    if code == 130:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)


if __name__ == "__main__":
    entry()
