"""Memory growth per instantiate/free cycle of the FMUs, against a trivial PythonFMU FMU.

Each FMU runs in its own process: 20 warm-up cycles, then ``--cycles`` cycles of
fmi2Instantiate, setupExperiment, enter/exitInitializationMode, one doStep, terminate and
fmi2FreeInstance through fmpy's ``FMU2Slave``; printed: the growth of the resident set size
(VmRSS) and of the Python heap (tracemalloc, a second run) per cycle.  Both include bounded
caches that fill once (numpy's small-buffer cache; the same allocations at 300 and at 900
cycles), so the figures fall as ``--cycles`` grows; a leak would not.  The trivial FMU (a
first-order lag with one input and one output, built here) is measured twice: with
PythonFMU 0.7.0's own FMI library and with the project's (``fmus/native/hsv_fmi2.c``), which
separates what the FMI library costs from what the slave and fmpy cost.

    python benchmarks/bench_instantiate.py [--cycles 1000]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

TRIVIAL_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Lag(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y += step_size * (self.u - self.y)
        return True
'''

CHILD = r'''
import gc, sys, tracemalloc
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, cycles, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
md = read_model_description(path)
unzip = extract(path)
def rss_kb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
def cycle(i):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{i}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    fmu.terminate()
    fmu.freeInstance()
for i in range(20):
    cycle(i)
gc.collect()
if mode == "rss":
    r0 = rss_kb()
    for i in range(cycles):
        cycle(i)
    gc.collect()
    print((rss_kb() - r0) / cycles)
else:
    tracemalloc.start()
    s0 = tracemalloc.take_snapshot()
    for i in range(cycles):
        cycle(i)
    gc.collect()
    s1 = tracemalloc.take_snapshot()
    print(sum(s.size_diff for s in s1.compare_to(s0, "filename")) / cycles / 1024)
'''


def measure(fmu: Path, cycles: int) -> tuple[float, float]:
    out = []
    for mode, n in (("rss", cycles), ("heap", cycles)):
        proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(n), mode],
                              capture_output=True, text=True, timeout=3600)
        if proc.returncode != 0:
            raise RuntimeError(f"{fmu.name}: {proc.stderr[-1500:]}")
        out.append(float(proc.stdout.split()[-1]))
    return out[0], out[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=1000)
    args = ap.parse_args(argv)
    from fmus.build import build_all
    from fmus.native_build import build_library, install_library
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="hsv_bench_inst_") as tmp:
        tmp = Path(tmp)
        fmus = build_all(tmp / "fmus")
        script = tmp / "lag.py"
        script.write_text(TRIVIAL_SLAVE)
        upstream = Path(FmuBuilder.build_FMU(script, dest=tmp / "Lag.fmu", needsExecutionTool=False))
        ours = tmp / "LagProjectLibrary.fmu"
        shutil.copyfile(upstream, ours)
        install_library(ours, build_library(tmp / "fmus" / ".native"))
        rows = [("trivial lag, PythonFMU's library", upstream), ("trivial lag, project's library", ours)]
        rows += [(name, path) for name, path in fmus.items()]
        print(f"{'FMU':34s} {'RSS kB/cycle':>13s} {'Python heap kB/cycle':>21s}   ({args.cycles} cycles)")
        for name, path in rows:
            rss, heap = measure(path, args.cycles)
            print(f"{name:34s} {rss:13.2f} {heap:21.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
