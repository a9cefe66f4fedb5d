"""What a first run costs in compilation of the model kernels (issue 13, part 5).

Every case runs in a fresh process with its own empty home and temporary folder under one
temporary directory (``NUMBA_CACHE_DIR`` and ``XDG_CACHE_HOME`` removed), so nothing on this
machine's caches is used or touched.  Compilation is measured by numba's own ``numba:compile``
events (the time of the outermost compilations, a caller's including its callees'), not by
wall time; wall times are printed next to them.

1. **cold compile per kernel** (library, empty cache, the library's archive off): the first call of each compiled entry
   point of the truth model (``truth_model_loads`` with every callee, ``truth_model_derivatives``,
   RK4, Dormand-Prince 5(4)) and of the CDM (derivatives, RK4, Dormand-Prince 5(4));
2. **build** of the 7 FMUs by one user (the kernels from the library's archive; 2b: compiled
   ahead of time without it);
3. **first run of a fresh user** with those FMUs (empty home): ``thesis_mach_tracking`` through
   ``orchestration.api.run_scenario`` (what ``hsv-cosim run`` calls), set-up and compile times;
4. **second run** of that user;
5. **fresh install**: a user with an empty home and no FMUs built: the same run, which builds the
   FMUs first (5b: the same without the library's archive of compiled kernels,
   ``HSV_COSIM_LIBRARY_KERNELS=0``: what a kernel edit costs until the archives are refreshed);
6. **unwritable home** (``HOME`` below a regular file, so that even root cannot create it): two
   successive loads of the truth-model plant FMU in fresh processes (fmpy: extract,
   instantiate, initialize, 10 doSteps).

    python benchmarks/bench_first_run.py [--stop-time-s 2200] [--skip-fresh-install]

The kernels compiled do not depend on the stop time; ``--stop-time-s`` shortens the loop only
(default: the scenario's 2200 s; its last event is at 1800 s).  Run it with the code to measure first on ``PYTHONPATH``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: prepended to every child: counts numba's outermost compilations and their seconds
LISTENER = textwrap.dedent("""
    import time as _t
    from numba.core import event as _ev
    _C = {"depth": 0, "t0": 0.0, "seconds": 0.0, "count": 0}
    class _L(_ev.Listener):
        def on_start(self, e):
            if _C["depth"] == 0:
                _C["t0"] = _t.perf_counter()
            _C["depth"] += 1
        def on_end(self, e):
            _C["depth"] -= 1
            if _C["depth"] == 0:
                _C["count"] += 1
                _C["seconds"] += _t.perf_counter() - _C["t0"]
    _ev.register("numba:compile", _L())
""")

KERNELS = LISTENER + textwrap.dedent("""
    import json, numpy as np
    from hsv_components.design_model import cdm
    from hsv_components.design_model.cdm_fit import fitted_cdm_model
    from hsv_components.physics.truth_model import TruthModel
    out = {}
    def timed(name, f):
        c0, t0 = _C["seconds"], _t.perf_counter()
        f()
        out[name] = {"compile_s": _C["seconds"] - c0, "wall_s": _t.perf_counter() - t0}
    m = TruthModel()
    x = np.array([2700.0, 0.035, 0.0, 31700.0, 0.035, 0, 0, 0, 0, 0, 0]); u = np.array([0.186, 0.748])
    timed("truth model: loads (with all callees)", lambda: m.loads(x, u))
    timed("truth model: derivatives", lambda: m.derivatives(0.0, x, u))
    timed("truth model: RK4 advance", lambda: m.advance(x, u, 0.01))
    timed("truth model: Dormand-Prince advance", lambda: m.advance_adaptive(x, u, 0.01))
    cm = fitted_cdm_model()
    timed("CDM: derivatives", lambda: cdm.cdm_derivatives(0.0, x, u, cm))
    timed("CDM: RK4 advance", lambda: cdm.cdm_advance(cm, x, u, 0.01))
    timed("CDM: Dormand-Prince advance", lambda: cdm.cdm_advance_adaptive(cm, x, u, 0.01))
    from hsv_components.analysis.kernels import warm_kernels
    timed("IMC controller: law + limit-aware step", lambda: warm_kernels(("limit_aware",)))
    print(json.dumps(out))
""")

BUILD = LISTENER + textwrap.dedent("""
    import json, sys
    from fmus.build import build_all
    t0 = _t.perf_counter()
    build_all(sys.argv[1])
    from hsv_components import jit  # counts the build's child process (portable kernels) too
    print(json.dumps({"wall_s": _t.perf_counter() - t0,
                      "compile_s": max(_C["seconds"], jit.compile_stats().seconds)}))
""")

RUN = LISTENER + textwrap.dedent("""
    import json, sys
    from orchestration import api
    t0 = _t.perf_counter()
    run = api.run_scenario("thesis_mach_tracking", sys.argv[1], fmu_dir=sys.argv[2], progress=True,
                           scenario__stop_time_s=float(sys.argv[3]))
    wall = _t.perf_counter() - t0
    loop = run.record.statistics.raw["wall_time_s"]
    from hsv_components import jit  # counts the FMU build's child process (portable kernels) too
    st = jit.compile_stats()
    print(json.dumps({"wall_s": wall, "loop_s": loop, "setup_s": wall - loop,
                      "compile_s": max(_C["seconds"], st.seconds),
                      "compilations": max(_C["count"], st.count),
                      "completed": run.record.completed}))
""")

LOAD = LISTENER + textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    t0 = _t.perf_counter()
    path = sys.argv[1]
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setReal([vr["elevator_rad"], vr["fuel_air_ratio"]],
                fmu.getReal([vr["trim_elevator_rad"], vr["trim_fuel_air_ratio"]]))
    for k in range(10):
        fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
    fmu.terminate()
    fmu.freeInstance()
    print(json.dumps({"wall_s": _t.perf_counter() - t0, "compile_s": _C["seconds"],
                      "compilations": _C["count"]}))
""")


def child(code: str, args: list[str], home: Path, tmp: Path, label: str, library: bool = True) -> dict:
    """``code`` in a fresh process with its own home and temporary folder; its JSON result.
    ``library``: the library's archive of compiled kernels is used (the default of hsv-cosim)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "HSV_COSIM_FMU_DIR",
                        "HSV_COSIM_KERNEL_CACHE_PATH", "HSV_COSIM_FMU_LIBRARY_DIR")}
    tmp.mkdir(parents=True, exist_ok=True)
    env.update(HOME=str(home), TMPDIR=str(tmp), HSV_COSIM_FMU_DIR=str(home / "fmus-unused"),
               # the default kernel cache, spelled out: the listener imports numba before
               # hsv_components could set it (as hsv-cosim up to issue 13 part 5 did)
               NUMBA_CACHE_DIR=str(home / ".cache" / "hsv-cosim" / "numba"))
    env["PYTHONPATH"] = os.environ.get("PYTHONPATH", str(ROOT))
    env["HSV_COSIM_LIBRARY_KERNELS"] = "1" if library else "0"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *args], env=env, cwd=tmp, capture_output=True,
                          text=True, timeout=1800)  # cwd: "-c" puts it first on sys.path
    if proc.returncode != 0:
        raise SystemExit(f"{label} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["process_wall_s"] = time.perf_counter() - t0
    res["stderr"] = [ln for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith("[")]
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time-s", type=float, default=2200.0,
                    help="stop time of the runs [s], after the scenario's last event at 1800 s (the compile"
                         " does not depend on it)")
    ap.add_argument("--skip-fresh-install", action="store_true",
                    help="skip case 5 (a run that builds the FMUs itself)")
    args = ap.parse_args(argv)
    if not args.stop_time_s > 1800.0:
        ap.error(f"--stop-time-s={args.stop_time_s:g}: allowed > 1800 (the scenario's 9.5 command is at 1800 s)")
    with tempfile.TemporaryDirectory(prefix="hsv_first_run_") as d:
        top = Path(d)

        def home(name: str) -> Path:
            p = top / name
            p.mkdir()
            return p

        print("1. cold compile per kernel (library, empty kernel cache, without the library's archive):")
        res = child(KERNELS, [], home("h_kernels"), top / "t_kernels", "kernels", library=False)
        total = 0.0
        for name, r in res.items():
            if name in ("process_wall_s", "stderr"):
                continue
            total += r["compile_s"]
            print(f"   {name:40s} compile {r['compile_s']:5.2f} s  (first call {r['wall_s']:5.2f} s)")
        print(f"   {'all kernels':40s} compile {total:5.2f} s")

        fmu_dir = top / "fmus"
        builder = home("h_builder")
        res = child(BUILD, [str(fmu_dir)], builder, top / "t_builder", "build")
        print(f"2. build of the 7 FMUs: {res['wall_s']:.1f} s, of which compiling {res['compile_s']:.1f} s")
        res = child(BUILD, [str(top / "fmus_no_archive")], home("h_builder_no_archive"),
                    top / "t_builder_no_archive", "build without the archive", library=False)
        print(f"2b. the same without the library's archive: {res['wall_s']:.1f} s, of which compiling"
              f" {res['compile_s']:.1f} s")

        user = home("h_user")
        for label in ("3. first run, fresh user (FMUs built)", "4. second run, same user"):
            r = child(RUN, [str(top / "out"), str(fmu_dir), str(args.stop_time_s)], user, top / "t_user", label)
            print(f"{label}: compile {r['compile_s']:.2f} s ({r['compilations']} compilations);"
                  f" set-up {r['setup_s']:.1f} s; loop {r['loop_s']:.1f} s; process {r['process_wall_s']:.1f} s")
            for line in r["stderr"]:
                print(f"     | {line}")

        if not args.skip_fresh_install:
            fresh = home("h_fresh")
            r = child(RUN, [str(top / "out_fresh"), str(top / "fmus_fresh"), str(args.stop_time_s)],
                      fresh, top / "t_fresh", "fresh install")
            print(f"5. fresh install (the run builds the FMUs): compile {r['compile_s']:.2f} s"
                  f" ({r['compilations']} compilations); set-up {r['setup_s']:.1f} s (build included);"
                  f" loop {r['loop_s']:.1f} s")
            for line in r["stderr"]:
                print(f"     | {line}")
            r = child(RUN, [str(top / "out_fresh_b"), str(top / "fmus_fresh_b"), str(args.stop_time_s)],
                      home("h_fresh_b"), top / "t_fresh_b", "fresh install without the archive", library=False)
            print(f"5b. the same without the library's archive: compile {r['compile_s']:.2f} s"
                  f" ({r['compilations']} compilations); set-up {r['setup_s']:.1f} s (build included)")

        (top / "a_file").write_text("")
        blocked = top / "a_file" / "home"  # below a regular file: nothing can create it
        for k in (1, 2):
            r = child(LOAD, [str(fmu_dir / "HsvTruthModelPlant.fmu")], blocked, top / "t_blocked",
                      "unwritable home")
            print(f"6.{k} unwritable home, plant FMU load {k}: compile {r['compile_s']:.2f} s"
                  f" ({r['compilations']} compilations); load + 10 steps {r['wall_s']:.2f} s;"
                  f" process {r['process_wall_s']:.1f} s")
            for line in r["stderr"][:2]:
                print(f"     | {line[:200]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
