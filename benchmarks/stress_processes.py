"""Process stress test of the FMUs and the master: many short processes, none may crash.

Runs ``--processes`` processes (1000 by default), ``--parallel`` at a time (2), each under an
address-space limit (``--memory-limit-mb``, 6000: the condition of the abort that was seen,
``corrupted double-linked list`` at interpreter exit, 2 in 482 processes with PythonFMU's FMI
library), cycling through five kinds:

``finish``
    ``hsv-cosim run`` of the trim hold, 5 s: must exit 0 with ``completed: true``.
``validation``
    a scenario that names a variable the plant does not have: must exit 2 (refused before
    anything runs).
``envelope``
    the thesis scenario without its connections: the open-loop plant leaves the alpha
    envelope (fmi2Discard at the smallest step): must exit 3 with the stop reason recorded.
``sigint``
    the thesis scenario, interrupted with SIGINT 0.2 to 2.5 s after its results file appears:
    must exit 130 with ``interrupted: true``; the metadata's ``interrupt_landed_in`` tells
    whether the signal landed inside an FMU call (counted separately).
``reinstantiate``
    a Python process that instantiates, steps, saves, serializes, restores, frees and
    re-instantiates every FMU through fmpy, with calls that must fail (fmi2Error: an output
    set, a step that does not continue the last one), two instances alive at once, and
    fmi2Reset: must exit 0.

A process is a **crash** if it ends on a signal other than the SIGINT it was sent (SIGABRT,
SIGSEGV, ...) or prints a heap or interpreter error (``corrupted``, ``double free``,
``Fatal Python error``, ...); any other exit status than its kind's is **unexpected**.  Prints
one line per kind and the totals; ``--json FILE`` writes them.  Exit status 1 on any crash or
unexpected exit.

    python benchmarks/stress_processes.py                       # 1000 processes, ~15-20 min
    python benchmarks/stress_processes.py --processes 100 --json stress.json
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
KINDS = ("finish", "validation", "envelope", "sigint", "reinstantiate")
EXPECTED_EXIT = {"finish": 0, "validation": 2, "envelope": 3, "sigint": 130, "reinstantiate": 0}
#: text in a process's output that means memory corruption or an interpreter crash
CRASH_TEXT = re.compile(r"corrupted|double free|free\(\): invalid|malloc\(\)|munmap_chunk|"
                        r"Segmentation fault|Fatal Python error|Aborted|core dumped|"
                        r"AddressSanitizer|Invalid read|Invalid write")
PROCESS_TIMEOUT_S = 300.0


def _cli() -> list[str]:
    return [sys.executable, "-c", "from orchestration.cli import entry; entry()"]


def write_scenarios(folder: Path) -> dict[str, Path]:
    """The scenario files of the kinds that run ``hsv-cosim run``."""
    trim = (SCENARIOS / "trim_hold.toml").read_text()
    thesis = (SCENARIOS / "thesis_mach_tracking.toml").read_text()
    finish = trim.replace("stop_time_s = 60.0", "stop_time_s = 5.0")
    invalid = finish.replace('from = "plant.mach"', 'from = "plant.mach_number"')
    open_loop = re.sub(r'\[\[connections\]\]\nfrom = "[^"]*"\nto = "[^"]*"\n', "", thesis)
    if finish == trim or invalid == finish or open_loop == thesis:
        raise RuntimeError("the shipped scenarios changed: the stress scenarios no longer differ")
    out = {}
    for name, text in (("finish", finish), ("validation", invalid), ("envelope", open_loop),
                       ("sigint", thesis)):
        out[name] = folder / f"stress_{name}.toml"
        out[name].write_text(text)
    return out


def _limit(memory_limit_mb: int):
    def set_limit():
        # a process started in the background of a shell inherits SIGINT ignored, and Python
        # then installs no KeyboardInterrupt handler: give the child the default disposition
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if memory_limit_mb > 0:
            n = memory_limit_mb * 1024 * 1024
            resource.setrlimit(resource.RLIMIT_AS, (n, n))
    return set_limit


def run_one(index: int, kind: str, scenarios: dict[str, Path], work: Path, fmu_dir: Path,
            memory_limit_mb: int, seed: int) -> dict:
    """Run process ``index`` of ``kind``; its outcome as a dict."""
    out_dir = work / f"run_{index:05d}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    if kind == "reinstantiate":
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "reinstantiate",
               "--fmu-dir", str(fmu_dir)]
    else:
        cmd = [*_cli(), "run", str(scenarios[kind]), "-o", str(out_dir), "--fmu-dir", str(fmu_dir),
               "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=str(work), preexec_fn=_limit(memory_limit_mb))
    sent_sigint = False
    if kind == "sigint":
        rng = random.Random(seed * 100003 + index)
        results = out_dir / "results.csv"
        deadline = time.monotonic() + 120.0
        while proc.poll() is None and not results.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.2, 2.5))
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            sent_sigint = True
    try:
        text, _ = proc.communicate(timeout=PROCESS_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        text, _ = proc.communicate()
        return {"index": index, "kind": kind, "outcome": "timeout", "returncode": None,
                "seconds": time.perf_counter() - t0, "tail": text[-800:]}
    rc = proc.returncode
    meta = {}
    try:
        meta = json.loads((out_dir / "metadata.json").read_text())
    except (OSError, ValueError):
        pass
    crash_signal = rc < 0 and not (sent_sigint and rc == -signal.SIGINT)
    crash_text = CRASH_TEXT.search(text or "")
    if crash_signal or crash_text:
        outcome = "crash"
    elif rc != EXPECTED_EXIT[kind]:
        outcome = "unexpected"
    elif kind == "finish" and meta.get("completed") is not True:
        outcome = "unexpected"
    elif kind == "sigint" and meta.get("interrupted") is not True:
        outcome = "unexpected"
    else:
        outcome = "ok"
    landed = str(meta.get("interrupt_landed_in", ""))
    return {"index": index, "kind": kind, "outcome": outcome, "returncode": rc,
            "signal": signal.Signals(-rc).name if rc is not None and rc < 0 else None,
            "crash_text": crash_text.group(0) if crash_text else None,
            "sigint_in_fmu": kind == "sigint" and landed.split(":")[0] not in ("", "the master"),
            "interrupt_landed_in": landed,
            "seconds": time.perf_counter() - t0,
            "tail": text[-800:] if outcome != "ok" else ""}


# ---------------------------------------------------------------------------- child process
def child_reinstantiate(fmu_dir: Path, cycles: int = 3, only: list[str] | None = None) -> int:
    """Instantiate / step / state / error / reset / free every FMU (or those named in
    ``only``) ``cycles`` times."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    fmus = sorted(fmu_dir.glob("*.fmu"))
    if only:
        fmus = [p for p in fmus if p.stem in only]
    elif len(fmus) < 7:
        print(f"reinstantiate: {len(fmus)} FMUs in {fmu_dir}, expected 7")
        return 4
    problems = []
    for path in fmus:
        md = read_model_description(str(path))
        unzip = extract(str(path))
        vr = {v.name: v for v in md.modelVariables}
        output = next(v.valueReference for v in md.modelVariables
                      if v.causality == "output" and v.type == "Real")
        reals_in = [v.valueReference for v in md.modelVariables
                    if v.causality == "input" and v.type == "Real"]
        for cycle in range(cycles):
            pair = []
            for k in range(2):  # two instances alive at once
                fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                                modelIdentifier=md.coSimulation.modelIdentifier,
                                instanceName=f"{path.stem}_{cycle}_{k}")
                fmu.instantiate(loggingOn=False)
                fmu.setupExperiment(startTime=0.0)
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
                pair.append(fmu)
            a, b = pair
            start = {r: v for r, v in zip(reals_in, a.getReal(reals_in))} if reals_in else {}
            t = 0.0
            for _ in range(3):
                if start:
                    a.setReal(list(start), list(start.values()))
                a.doStep(currentCommunicationPoint=t, communicationStepSize=0.01)
                t += 0.01
            state = a.getFMUstate()
            blob = a.serializeFMUstate(state)
            state2 = b.deSerializeFMUstate(blob)
            b.setFMUstate(state2)  # b takes a's state (same FMU)
            if b.getReal([output]) != a.getReal([output]):
                problems.append(f"{path.stem}: restored output differs")
            for call, expect in ((lambda: a.setReal([output], [1.0]), "an output set"),
                                 (lambda: a.doStep(currentCommunicationPoint=t + 1.0,
                                                   communicationStepSize=0.01),
                                  "a step that does not continue")):
                try:
                    call()
                    problems.append(f"{path.stem}: {expect} was accepted")
                except FMICallException as exc:
                    if exc.status != 3:  # fmi2Error, not fmi2Fatal
                        problems.append(f"{path.stem}: {expect} gave status {exc.status}")
            a.setFMUstate(state)  # the state taken before the errors is usable
            a.doStep(currentCommunicationPoint=t, communicationStepSize=0.01)
            a.freeFMUstate(state)
            b.freeFMUstate(state2)
            b.reset()
            b.setupExperiment(startTime=0.0)
            b.enterInitializationMode()
            b.exitInitializationMode()
            b.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
            for fmu in pair:
                fmu.terminate()
                fmu.freeInstance()
        del vr
    if problems:
        print("reinstantiate problems:\n  " + "\n  ".join(problems))
        return 5
    return 0


# ---------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=1000)
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--memory-limit-mb", type=int, default=6000,
                    help="address-space limit of each process (0: none)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fmu-dir", help="the FMUs (built there first if needed)")
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--child", choices=["reinstantiate"], help=argparse.SUPPRESS)
    ap.add_argument("--only", nargs="*", help=argparse.SUPPRESS)
    ap.add_argument("--cycles", type=int, default=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child_reinstantiate(Path(args.fmu_dir).resolve(), args.cycles, args.only)
    if args.processes < 1 or args.parallel < 1:
        ap.error("--processes and --parallel must be >= 1")
    from fmus.build import build_all

    with tempfile.TemporaryDirectory(prefix="hsv_stress_") as tmp:
        work = Path(tmp)
        fmu_dir = Path(args.fmu_dir).resolve() if args.fmu_dir else work / "fmus"
        build_all(fmu_dir)
        scenarios = write_scenarios(work)
        plan = [(i, KINDS[i % len(KINDS)]) for i in range(args.processes)]
        t0 = time.perf_counter()
        results = []
        with ThreadPoolExecutor(max_workers=args.parallel) as pool:
            futures = [pool.submit(run_one, i, kind, scenarios, work, fmu_dir,
                                   args.memory_limit_mb, args.seed) for i, kind in plan]
            for n, fut in enumerate(futures, 1):
                r = fut.result()
                results.append(r)
                if r["outcome"] != "ok":
                    print(f"process {r['index']} ({r['kind']}): {r['outcome']}, exit"
                          f" {r['returncode']} {r.get('signal') or ''}\n{r['tail']}", flush=True)
                if n % 50 == 0:
                    print(f"  {n}/{len(plan)} processes, {time.perf_counter() - t0:.0f} s",
                          flush=True)
        wall = time.perf_counter() - t0
    by_kind = {k: Counter(r["outcome"] for r in results if r["kind"] == k) for k in KINDS}
    totals = Counter(r["outcome"] for r in results)
    signals = Counter(r["signal"] for r in results if r["outcome"] == "crash" and r["signal"])
    in_fmu = sum(1 for r in results if r["sigint_in_fmu"])
    print(f"{'kind':14s} {'runs':>5s} {'ok':>5s} {'crash':>6s} {'unexpected':>10s} {'timeout':>8s}")
    for k in KINDS:
        c = by_kind[k]
        print(f"{k:14s} {sum(c.values()):5d} {c['ok']:5d} {c['crash']:6d} {c['unexpected']:10d}"
              f" {c['timeout']:8d}")
    print(f"{'total':14s} {len(results):5d} {totals['ok']:5d} {totals['crash']:6d}"
          f" {totals['unexpected']:10d} {totals['timeout']:8d}")
    print(f"aborts (SIGABRT) {signals.get('SIGABRT', 0)}, segfaults (SIGSEGV)"
          f" {signals.get('SIGSEGV', 0)}, other crashes {totals['crash'] - sum(signals.values())}")
    print(f"SIGINT landed inside an FMU call in {in_fmu} of {by_kind['sigint']['ok']} interrupted runs")
    print(f"{len(results)} processes, {args.parallel} at a time, address space limit"
          f" {args.memory_limit_mb} MB: {wall:.0f} s")
    figures = {"processes": len(results), "parallel": args.parallel,
               "memory_limit_mb": args.memory_limit_mb, "wall_s": wall,
               "by_kind": {k: dict(v) for k, v in by_kind.items()}, "totals": dict(totals),
               "crash_signals": dict(signals), "sigint_inside_fmu": in_fmu,
               "failures": [r for r in results if r["outcome"] != "ok"]}
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return 0 if totals["ok"] == len(results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
