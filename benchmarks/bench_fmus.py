"""Cost of one communication step of the FMUs, against the same work in Python.

Every FMU is timed on four paths, each ``set inputs + doStep + get outputs``:

* **fmpy**: ``FMU2Slave.setReal`` / ``doStep`` / ``getReal`` (fmpy builds the ctypes arrays on
  every call and checks every status in Python);
* **fmpy arrays**: fmpy's ``fmi2SetReal`` / ``fmi2DoStep`` / ``fmi2GetReal`` wrappers with
  arrays built once (fmpy's per-call Python wrapper is still in);
* **ctypes**: ``ctypes.CFUNCTYPE`` prototypes bound once to the FMU's library and arrays built
  once, the calls :mod:`orchestration.fmi_binding` makes, i.e. what the FMU itself costs a Python
  host with fixed connection tables;
* **C host**: the same calls from a C program (``benchmarks/fmi_host_bench.c``, compiled with
  ``gcc`` into a temporary folder; skipped without it) in its own process, the way libcosim or
  ecos call the FMU.  Its thread has no Python thread state: PythonFMU 0.7.0's library
  created and deleted one around every FMI call; the project's FMI library
  (``fmus/native/hsv_fmi2.c``) keeps one per such thread.  It runs after the other loops
  (not interleaved with them), from a fresh instance started from its start values.

The FMUs:

* plant (``HsvTruthModelPlant``), h = 0.01 s (its default integrator: Dormand--Prince 5(4) at
  rtol 1e-6), held at its trim: setReal (2 inputs) + doStep + getReal (every Real output),
  against ``TruthModel.advance_adaptive`` (same integrator, tolerance and step memory) +
  ``TruthModel.loads`` called directly in the same process (the same physics work); the
  ratio target is <= 1.2.
* actuator (``HsvActuator``): setReal (2 commands) + doStep + getReal (4 Real outputs).
* IMC controller (``HsvImcController``, exact variant, the default limit-aware law): setReal
  (every Real input: the plant's trim, M_r = 8.89, gamma_r = 0) + doStep + getReal (every Real
  output); and the same FMU with ``limit_aware = false`` (the thesis's law alone, row "IMC
  thesis law"; ctypes and fmpy only: the C host starts its own instance from the start values).
* LQR controller (``HsvLqrController``, v_alpha): setReal (every Real input: the trim) +
  doStep + getReal (every Real output).

Builds the FMUs into the FMU cache (:mod:`fmus.build`) unless ``--fmu-dir`` is given.
Times are the best of several repeats of a loop, the variants interleaved within every repeat
(this is a shared VM: the minimum is the least disturbed); every repeat restarts from the
start state (``setFMUstate``) so the unstable short period never grows.
Run: ``python benchmarks/bench_fmus.py``.
"""
from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference  # noqa: E402

from fmus.hsv_fmu_support.plant import DEFAULT_INTEGRATOR_RTOL  # noqa: E402

H_S = 0.01       # the step of the target
EXTRA_H_S = (0.05,)  # for information: the FMI cost per step is fixed, the physics grows with h
STEPS = 50       # per repeat: short loops, so that some of them run undisturbed on a shared VM
REPEATS = 41
#: the IMC controller FMU with limit_aware = false (the thesis's law alone; no C host figure)
THESIS_LAW = "IMC thesis law"
PATHS = ("fmpy", "fmpy_arrays", "ctypes")

# the prototypes of orchestration.fmi_binding (foreign-function objects independent of fmpy's)
_REALS = ctypes.CFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double))
_DO_STEP = ctypes.CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)


def _open(path: Path, unzip_root: Path, name: str, start: dict | None = None):
    """An initialized FMU2Slave, {name: value reference}, [value references of Real outputs],
    [names of Real inputs]; ``_UNZIPPED[fmu]`` = (model description, unzip folder)."""
    md = read_model_description(str(path))
    unz = extract(str(path), unzipdir=str(unzip_root / name))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for k, value in (start or {}).items():
        if isinstance(value, bool):
            fmu.setBoolean([vr[k]], [value])
        else:
            fmu.setReal([vr[k]], [value])
    fmu.exitInitializationMode()
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    ins = [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    _UNZIPPED[fmu] = (md, unz)
    return fmu, vr, outs, ins


_UNZIPPED: dict = {}


def compile_c_host(folder: Path) -> tuple[Path | None, str]:
    """(path of the compiled benchmarks/fmi_host_bench.c, "") or (None, why not)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None, "no gcc on PATH"
    exe = folder / "fmi_host_bench"
    r = subprocess.run([gcc, "-O2", "-o", str(exe), str(ROOT / "benchmarks" / "fmi_host_bench.c"),
                        "-ldl"], capture_output=True, text=True)
    return (exe, "") if r.returncode == 0 else (None, f"gcc failed: {r.stderr.strip()[-300:]}")


def c_host_us(exe: Path, fmu, in_refs, in_values, outs, h_s=H_S) -> tuple[float | None, str]:
    """(best us per step of set + doStep + get from a C host, "") or (None, why not).

    A fresh instance of ``fmu``'s unzipped FMU in a child process; it starts from its start
    values with ``in_values`` set after initialization (as the loops above)."""
    md, unz = _UNZIPPED[fmu]
    libpython = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    so = Path(unz, "binaries", "linux64", md.coSimulation.modelIdentifier + ".so")
    args = [str(exe), str(libpython), str(so), Path(unz, "resources").as_uri(), md.guid, repr(h_s),
            str(_steps(h_s)), str(REPEATS), str(len(in_refs))]
    for vr, value in zip(in_refs, in_values):
        args += [str(vr), repr(float(value))]
    args += [str(len(outs)), *map(str, outs)]
    # the embedded interpreter finds its environment through the python3 first on PATH
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600)
    for line in r.stdout.splitlines():
        if line.startswith("best_us_per_step "):
            note = "" if r.returncode == 0 else (f"exit status {r.returncode} in the teardown,"
                                                  " after the timed loops (docs/fmus.md)")
            return float(line.split()[1]), note
    return None, f"C host failed (exit status {r.returncode}): {r.stderr.strip()[-300:]}"


def _steps(h_s: float) -> int:
    """Steps per loop: STEPS, but at most 2 s of flight (the short period is unstable)."""
    return min(STEPS, int(round(2.0 / h_s)))


def interleaved_best_us(variants: dict) -> dict:
    """Best time per step [us] of each variant ``name: (run, reset, steps)``.

    The variants take turns within every repeat, so a slow spell of this shared machine hits
    them alike; the minimum over the repeats is the least disturbed loop.
    """
    best = {name: float("inf") for name in variants}
    for _ in range(REPEATS):
        for name, (run, reset, steps) in variants.items():
            reset()
            t0 = time.perf_counter()
            run()
            best[name] = min(best[name], (time.perf_counter() - t0) / steps * 1e6)
    return best


def fmu_loops(fmu, state0, inputs, values, outs, h_s=H_S, tag=""):
    """The loops ``set inputs + doStep + get outputs`` from ``state0`` on the three PATHS."""
    steps = _steps(h_s)

    def high_level():
        t = 0.0
        for k in range(steps):
            fmu.setReal(inputs, values)
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h_s)
            fmu.getReal(outs)
            t = (k + 1) * h_s

    n_in, n_out = len(inputs), len(outs)
    vr_in = (fmi2ValueReference * n_in)(*inputs)
    val_in = (fmi2Real * n_in)(*values)
    vr_out = (fmi2ValueReference * n_out)(*outs)
    val_out = (fmi2Real * n_out)()
    c = fmu.component

    def fmpy_arrays():
        t = 0.0
        for k in range(steps):
            fmu.fmi2SetReal(c, vr_in, n_in, val_in)
            fmu.fmi2DoStep(c, t, h_s, 1)
            fmu.fmi2GetReal(c, vr_out, n_out, val_out)
            t = (k + 1) * h_s

    set_real = _REALS(("fmi2SetReal", fmu.dll))
    get_real = _REALS(("fmi2GetReal", fmu.dll))
    do_step = _DO_STEP(("fmi2DoStep", fmu.dll))
    cv = c_void_p(c)

    def raw():
        t = 0.0
        for k in range(steps):
            if set_real(cv, vr_in, n_in, val_in) or do_step(cv, t, h_s, 1) \
                    or get_real(cv, vr_out, n_out, val_out):
                raise RuntimeError(f"{tag}: an FMI call failed at t = {t} s")
            t = (k + 1) * h_s

    reset = lambda: fmu.setFMUstate(state0)  # noqa: E731
    return {tag + "fmpy": (high_level, reset, steps), tag + "fmpy_arrays": (fmpy_arrays, reset, steps),
            tag + "ctypes": (raw, reset, steps)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", help="folder with the built FMUs (default: build them into the FMU cache)")
    args = ap.parse_args(argv)
    if args.fmu_dir:
        paths = {p.stem: p for p in Path(args.fmu_dir).glob("*.fmu")}
    else:
        from fmus.build import build_all
        paths = build_all()

    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel
    from hsv_components.units import FT

    with tempfile.TemporaryDirectory(prefix="bench_fmus_") as tmp:
        plant, pvr, pouts, _ = _open(paths["HsvTruthModelPlant"], Path(tmp), "plant")
        u_trim = plant.getReal([pvr["trim_elevator_rad"], pvr["trim_fuel_air_ratio"]])
        plant_inputs = [pvr["elevator_rad"], pvr["fuel_air_ratio"]]
        plant_state0 = plant.getFMUstate()
        trim_out = dict(zip([n for n in pvr if pvr[n] in pouts], plant.getReal(pouts)))
        trim_out.update(elevator_rad=u_trim[0], fuel_air_ratio=u_trim[1], mach_ref=8.89,
                        gamma_ref_rad=0.0, velocity_ref_m_s=trim_out["velocity_m_s"],
                        alpha_ref_rad=trim_out["alpha_rad"])

        model = TruthModel()
        tr = trim(model, mach=8.89, altitude_m=104_007.0 * FT)
        u = tr.input.copy()

        def direct_loop(h_s: float):
            x_box = [tr.state.copy()]
            steps = _steps(h_s)

            def run():
                # the FMU's default integrator: Dormand-Prince 5(4) at its default rtol, the step
                # memory carried from call to call as the FMU carries it
                x, h_next = x_box[0], 0.0
                for _ in range(steps):
                    x, h_next, _ = model.advance_adaptive(x, u, h_s, rtol=DEFAULT_INTEGRATOR_RTOL, h_try_s=h_next)
                    model.loads(x, u)

            return run, lambda: x_box.__setitem__(0, tr.state.copy()), steps

        rows = []
        for h_s in (H_S,) + EXTRA_H_S:
            loops = fmu_loops(plant, plant_state0, plant_inputs, u_trim, pouts, h_s)
            loops["direct"] = direct_loop(h_s)
            best = interleaved_best_us(loops)
            rows.append((h_s, best))

        others = {}  # name: (n_in, n_out)
        others_inputs, others_outs = {}, {}
        loops = {}
        opened = []
        for label, key, start in (("actuator", "HsvActuator", {"init_elevator_rad": u_trim[0],
                                                                "init_fuel_air_ratio": u_trim[1]}),
                                  ("IMC controller", "HsvImcController", None),
                                  (THESIS_LAW, "HsvImcController", {"limit_aware": False}),
                                  ("LQR controller", "HsvLqrController", None)):
            fmu, vr, outs, ins = _open(paths[key], Path(tmp), key + ("_thesis" if start and "limit_aware" in start
                                                                      else ""), start)
            opened.append(fmu)
            if key == "HsvActuator":
                in_refs, in_values = [vr["elevator_cmd_rad"], vr["fuel_air_ratio_cmd"]], list(u_trim)
            else:
                in_refs, in_values = [vr[n] for n in ins], [trim_out[n] for n in ins]
            fmu.setReal(in_refs, in_values)
            loops.update(fmu_loops(fmu, fmu.getFMUstate(), in_refs, in_values, outs, tag=label + ":"))
            others[label] = (len(in_refs), len(outs))
            others_inputs[label], others_outs[label] = (in_refs, in_values), outs
        best_others = interleaved_best_us(loops)
        for f in [plant] + opened:
            f.terminate()
            f.freeInstance()

        # the C host last, one child process after the other (nothing else runs meanwhile)
        exe, c_note = compile_c_host(Path(tmp))
        c_host = {}
        if exe is not None:
            for h_s, b in rows:
                b["C host"], c_host[("plant", h_s)] = c_host_us(exe, plant, plant_inputs, u_trim,
                                                                pouts, h_s)
            for (label, (n_in, n_out)), fmu in zip(list(others.items()), opened):
                if label == THESIS_LAW:  # the C host starts from the start values (the default law)
                    continue
                in_refs, in_values = others_inputs[label]
                best_others[label + ":C host"], c_host[(label, H_S)] = c_host_us(
                    exe, fmu, in_refs, in_values, others_outs[label])

    print(f"plant FMU: setReal(2) + doStep + getReal({len(pouts)} Real outputs), against"
          " TruthModel.advance_adaptive + loads called directly (best of"
          f" {REPEATS} loops of min({STEPS}, 2 s / h) steps) [us per step]")
    def us(value) -> str:
        return "     -" if value is None else f"{value:6.1f}"

    print("   h [s]    fmpy  fmpy arrays  ctypes  C host  direct  ratio fmpy  ratio ctypes")
    for h_s, b in rows:
        d = b["direct"]
        print(f"  {h_s:6.3f}  {b['fmpy']:6.1f}  {b['fmpy_arrays']:11.1f}  {b['ctypes']:6.1f}"
              f"  {us(b.get('C host'))}  {d:6.1f}  {b['fmpy'] / d:10.2f}  {b['ctypes'] / d:12.2f}")
    h_s, b = rows[0]
    d = b["direct"]
    for path in ("ctypes", "fmpy"):
        r = b[path] / d
        print(f"ratio FMU ({path}) / direct at h = {h_s} s: {r:.2f} (target <= 1.2:"
              f" {'met' if r <= 1.2 else 'MISSED'}); FMI cost {b[path] - d:.1f} us per step")
    print(f"  of which fmpy's own wrappers: {b['fmpy'] - b['ctypes']:.1f} us per step"
          f" (fmpy arrays: {b['fmpy_arrays'] - b['ctypes']:.1f} us)")
    if b.get("C host") is not None:
        r = b["C host"] / d
        print(f"ratio FMU (C host) / direct at h = {h_s} s: {r:.2f} (target <= 1.2:"
              f" {'met' if r <= 1.2 else 'MISSED'}); FMI cost {b['C host'] - d:.1f} us per step")
    print(f"other FMUs, h = {H_S} s, setReal + doStep + getReal [us per step]:")
    print("  FMU              in  out    fmpy  fmpy arrays  ctypes  C host")
    for label, (n_in, n_out) in others.items():
        g = {p: best_others.get(label + ":" + p) for p in PATHS + ("C host",)}
        print(f"  {label:15s}  {n_in:2d}  {n_out:3d}  {g['fmpy']:6.1f}  {g['fmpy_arrays']:11.1f}"
              f"  {g['ctypes']:6.1f}  {us(g['C host'])}")
    notes = sorted({n for n in c_host.values() if n}) if exe is not None else [c_note]
    for note in notes:
        print(f"C host: {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
