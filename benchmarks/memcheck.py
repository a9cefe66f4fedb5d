"""The FMUs under memory checkers: valgrind (memcheck) and CPython's debug allocator.

1. **valgrind** (``PYTHONMALLOC=malloc``, so that every Python object is a malloc block
   valgrind watches): the ``reinstantiate`` child of ``stress_processes.py`` (instantiate,
   step, save, serialize, restore, fmi2Error calls, reset, free; two instances at once) on the
   FMUs named by ``--valgrind-fmus``, and a **baseline** process that loads the same libraries
   (fmpy, numpy, scipy, numba, hsv_components) and trims the truth model without any FMU.
   Every error valgrind reports is classified by its kind and its innermost frame; printed:
   the errors inside the FMI library, the errors in CPython below an FMI call (and whether the
   baseline has the same kind in the same function: CPython 3.11 under valgrind reports
   uninitialised values in its integer parsing, ``get_small_int``, without any FMU), the
   reads or writes of freed or unallocated memory, and the errors the baseline does not have.
2. **PYTHONMALLOC=debug -X dev** (CPython's debug hooks: freed memory is overwritten and
   checked, buffer under/overflows and API calls without the GIL are fatal): one process of
   each kind of the stress test (``finish``, ``validation``, ``envelope``, ``sigint``,
   ``reinstantiate`` on all FMUs); printed: exit status and any ``Fatal Python error`` or
   ``Debug memory block`` report.

Exit status 1 if valgrind reports an error inside the FMI library, a read or write of freed or
unallocated memory outside the dynamic loader, or a debug-allocator run crashes.

    python benchmarks/memcheck.py            # ~5 min
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STRESS = ROOT / "benchmarks" / "stress_processes.py"
BASELINE = ("import json, fmpy, numpy, scipy.optimize, numba\n"
            "from hsv_components.physics.truth_model import TruthModel\n"
            "from hsv_components.operating_points.trim import trim\n"
            "trim(TruthModel(), mach=8.89, altitude_m=31701.3, gamma_rad=0.0)\n"
            # what fmi2SerializeFMUstate / fmi2DeSerializeFMUstate do in Python: a JSON round trip
            "doc = {'variables': {'x': [1.5, 2, 3], 'n': 12345}, 'clock': {'steps': 7}}\n"
            "json.loads(json.dumps(doc).encode())\n")
#: valgrind's known false positive of glibc's dynamic loader (SSE2 strncmp reads whole words)
LOADER_FRAMES = ("is_dst", "_dl_dst_count", "_dl_dst_substitute")


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))


def valgrind_errors(log: str) -> list[tuple[str, tuple[str, ...]]]:
    """(kind, frames) of every error in a valgrind log."""
    out = []
    for block in re.split(r"\n==\d+== \n", log):
        m = re.search(r"==\d+== (Invalid (?:read|write|free)[^\n]*|Use of uninitialised value[^\n]*|"
                      r"Conditional jump[^\n]*|Mismatched free[^\n]*|Syscall param[^\n]*|"
                      r"Source and destination overlap[^\n]*)", block)
        if m:
            frames = tuple(re.findall(r"(?:at|by) 0x[0-9A-Fa-f]+: ([^\n]*)", block))
            out.append((re.sub(r" of size \d+", "", m.group(1)), frames))
    return out


def run_valgrind(cmd: list[str], log_file: Path) -> tuple[int, list]:
    vg = ["valgrind", "--error-exitcode=99", "--errors-for-leak-kinds=none", "--num-callers=20",
          f"--log-file={log_file}"]
    proc = subprocess.run(vg + cmd, env=dict(_env(), PYTHONMALLOC="malloc"), capture_output=True,
                          text=True, timeout=3600)
    return proc.returncode, valgrind_errors(log_file.read_text())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--valgrind-fmus", nargs="*", default=["HsvActuator", "HsvImcController", "HsvSensor"])
    ap.add_argument("--no-debug-allocator", action="store_true", help="skip part 2")
    args = ap.parse_args(argv)
    from fmus.build import build_all
    bad = False
    with tempfile.TemporaryDirectory(prefix="hsv_memcheck_") as tmp:
        tmp = Path(tmp)
        fmu_dir = tmp / "fmus"
        build_all(fmu_dir)
        # ---- 1. valgrind
        if shutil.which("valgrind") is None:
            print("valgrind: not installed (apt-get install valgrind): skipped")
        else:
            t0 = time.perf_counter()
            rc_b, base = run_valgrind([sys.executable, "-c", BASELINE], tmp / "baseline.log")
            rc_f, fmu = run_valgrind([sys.executable, str(STRESS), "--child", "reinstantiate",
                                      "--fmu-dir", str(fmu_dir), "--cycles", "2",
                                      "--only", *args.valgrind_fmus], tmp / "fmus.log")
            def name(frame: str) -> str:
                return frame.split(" (")[0]

            def ours(frame: str) -> bool:  # a frame of the FMI library (exported or static)
                return frame.startswith("fmi2") or "binaries/linux64/" in frame

            base_contexts = {(k, name(f[0])) for k, f in base if f}
            in_library = [(k, f) for k, f in fmu if f and ours(f[0])]
            through = [(k, f) for k, f in fmu if any(ours(fr) for fr in f)]
            freed = [(k, f) for k, f in fmu if k.startswith("Invalid")
                     and not any(name(fr) in LOADER_FRAMES for fr in f)]
            loader = [(k, f) for k, f in fmu if k.startswith("Invalid") and (k, f) not in freed]
            new = Counter((k, name(f[0]), name(f[1]) if len(f) > 1 else "") for k, f in fmu
                          if f and (k, name(f[0])) not in base_contexts)
            print(f"valgrind ({time.perf_counter() - t0:.0f} s; FMUs {', '.join(args.valgrind_fmus)};"
                  f" child exit {rc_f}, baseline exit {rc_b})")
            print(f"  errors reported: FMU process {len(fmu)}, baseline (no FMU) {len(base)}")
            print(f"  errors inside the FMI library (innermost frame): {len(in_library)}; errors in"
                  f" CPython below an FMI call: {len(through)}, all of kinds and innermost frames the"
                  f" baseline has too: {all((k, name(f[0])) in base_contexts for k, f in through)}")
            print(f"  invalid reads/writes/frees outside the dynamic loader: {len(freed)}"
                  f" (in the loader's strncmp, valgrind's known false positive: {len(loader)})")
            print(f"  errors of a kind and innermost frame the baseline does not have: {sum(new.values())}")
            for (k, f0, f1), n in new.most_common(10):
                print(f"    {n:4d}  {k}: {f0} < {f1}")
            for k, f in (in_library + freed)[:5]:
                print(f"  ! {k}: {' < '.join(name(fr) for fr in f[:8])}")
            bad |= bool(in_library or freed)
        # ---- 2. CPython's debug allocator
        if args.no_debug_allocator:
            return 1 if bad else 0
        import importlib.util
        spec = importlib.util.spec_from_file_location("stress_processes", STRESS)
        stress = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(stress)
        KINDS, write_scenarios = stress.KINDS, stress.write_scenarios
        scenarios = write_scenarios(tmp)
        env = dict(_env(), PYTHONMALLOC="debug", PYTHONDEVMODE="1")
        print("PYTHONMALLOC=debug -X dev:")
        for kind in KINDS:
            out_dir = tmp / f"debug_{kind}"
            if kind == "reinstantiate":
                cmd = [sys.executable, "-X", "dev", str(STRESS), "--child", "reinstantiate",
                       "--fmu-dir", str(fmu_dir)]
            else:
                cmd = [sys.executable, "-X", "dev", "-c", "from orchestration.cli import entry; entry()",
                       "run", str(scenarios[kind]), "-o", str(out_dir), "--fmu-dir", str(fmu_dir), "--quiet"]
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                    env=env, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
            if kind == "sigint":
                while proc.poll() is None and not (out_dir / "results.csv").exists():
                    time.sleep(0.02)
                time.sleep(1.5)
                proc.send_signal(signal.SIGINT)
            text, _ = proc.communicate(timeout=1800)
            found = re.findall(r"Fatal Python error[^\n]*|Debug memory block[^\n]*|corrupted[^\n]*", text)
            crashed = proc.returncode < 0 or bool(found)
            bad |= crashed
            print(f"  {kind:14s} exit {proc.returncode:4d}  {'CRASH ' + '; '.join(found[:3]) if crashed else 'no report'}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
