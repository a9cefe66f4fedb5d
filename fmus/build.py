"""Build every hsv-cosim FMU into one folder: ``build_all(dest_dir, force=False)``.

Each FMU is built with PythonFMU's Python builder API
(:meth:`pythonfmu.builder.FmuBuilder.build_FMU`) from its slave script in ``fmus/``, with two
project files copied into the FMU's ``resources/``: the physics library ``hsv_components``
(``*.py`` and ``data/*.json`` only) and the shared plumbing ``fmus/hsv_fmu_support``, plus a
``requirements.txt`` with the pinned run-time packages (``pythonfmu deploy`` reads it).
Capability flags: ``needsExecutionTool=false``, ``canGetAndSetFMUstate=true``,
``canSerializeFMUstate=true`` (``canHandleVariableCommunicationStepSize`` stays true).

After the PythonFMU build, ``modelDescription.xml`` is patched from the slave's interface
table (:mod:`hsv_fmu_support.model_description`: units, min/max, DefaultExperiment, output
dependencies, InitialUnknowns), PythonFMU's prebuilt FMI library is replaced by the project's
(``fmus/native/hsv_fmi2.c``, compiled by :mod:`native_build`: PythonFMU's corrupts the Python
heap), and the FMU is checked with ``fmpy.validation.validate_fmu`` (a problem is an error).

Compiled kernels: the FMUs that run the model kernels (all but the actuator and the sensor)
ship them compiled.  Before the first of them is built, :func:`compiled_kernel_folders`
has a child process load every kernel of the truth model, the CDM and the controller from the
library's archive (``hsv_components/data/kernel_cache``, compiled for the x86-64 baseline CPU),
or compile them for that CPU when the archive is not current (about 30 s; once per process);
numba's cache files go into the FMU's ``resources/kernel_cache/<tag>-<digest>/`` and into
``<dest>/.kernel_cache/`` (the master's read-only kernel cache for the scenario checks).  The
cache is keyed by the sources' content, so the FMU's unzipped copy of ``hsv_components`` finds
it wherever it is unzipped; numba uses it on any x86-64 machine with the build's Python
version and numba version.  The library's archives that are current (one per supported Python,
:func:`current_kernel_archives`) go into ``resources/kernel_archives/``, so that the FMU runs
without compiling under the other supported Pythons too; otherwise it compiles (and logs it).

Cache: the SHA-256 of every source that goes into an FMU (the slave script, hsv_fmu_support,
hsv_components' ``*.py`` and ``data/*.json``, this file, the requirements and the PythonFMU
version) is stored next to the FMU as ``<Name>.fmu.build.json``; an FMU whose stored hash
equals the current one is not rebuilt (``force=True`` rebuilds anyway).

To add an FMU (the controllers): write ``fmus/<name>_fmu.py`` with one ``HsvSlave`` subclass
and append an :class:`FmuSpec` to :data:`FMUS`.

Destination: by default the per-user cache folder, ``$XDG_CACHE_HOME/hsv-cosim/fmus`` (else
``~/.cache/hsv-cosim/fmus``), or ``$HSV_COSIM_FMU_DIR``: every command (``build-fmus``,
``run``, ``campaign``, ``export-ssp``, ...) uses the same cache unless given ``--fmu-dir``.

Command line: ``hsv-cosim build-fmus [-o DIR] [--force]`` or ``python -m fmus.build``.
"""
from __future__ import annotations

import argparse
import atexit
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import hsv_components

from .hsv_fmu_support.runtime import (KERNEL_ARCHIVES_NAME, KERNEL_CACHE_NAME, MANIFEST_NAME, package_files,
                                      package_hash)
from .native_build import SOURCE as NATIVE_SOURCE
from .native_build import build_library, install_library

HERE = Path(__file__).resolve().parent
SUPPORT_DIR = HERE / "hsv_fmu_support"
LIBRARY_DIR = Path(hsv_components.__file__).resolve().parent


def default_fmu_dir() -> Path:
    """The FMU cache every command uses by default (see the module docstring)."""
    explicit = os.environ.get("HSV_COSIM_FMU_DIR")
    if explicit:
        return Path(explicit)
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "hsv-cosim" / "fmus"

#: capability flags passed to the PythonFMU builder
BUILD_OPTIONS = {"needsExecutionTool": False, "canGetAndSetFMUstate": True,
                 "canSerializeFMUstate": True}
#: packages the FMUs import at run time (hsv_components' dependencies), pinned in pyproject.toml
RUNTIME_PACKAGES = ("numpy", "scipy", "numba", "llvmlite")
_CACHE_SUFFIX = ".build.json"



@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model identifier (= the slave class name) and its script in ``fmus/``;
    ``kernels``: it runs the compiled model kernels, and ships their cache."""

    model_identifier: str
    script: str
    kernels: bool = True


#: every FMU of the project, in build order
FMUS: tuple[FmuSpec, ...] = (
    FmuSpec("HsvTruthModelPlant", "hsv_plant_fmu.py"),
    FmuSpec("HsvCdmPlant", "hsv_cdm_plant_fmu.py"),
    FmuSpec("HsvActuator", "hsv_actuator_fmu.py", kernels=False),
    FmuSpec("HsvImcController", "hsv_imc_controller_fmu.py"),
    FmuSpec("HsvLqrController", "hsv_lqr_controller_fmu.py"),
    FmuSpec("HsvSensor", "hsv_sensor_fmu.py", kernels=False),
    FmuSpec("HsvZeroDynamicsController", "hsv_zero_dynamics_controller_fmu.py"),
)


@dataclass(frozen=True)
class BuildResult:
    path: Path
    rebuilt: bool
    seconds: float
    source_hash: str


def requirements_text() -> str:
    """``requirements.txt`` of the FMUs: hsv-cosim's pins of the run-time packages (its
    installed metadata, which pyproject.toml made), else the installed versions."""
    pins: dict[str, str] = {}
    try:
        deps = metadata.requires("hsv-cosim") or []
    except metadata.PackageNotFoundError:
        deps = []
    for dep in deps:
        if ";" in dep:  # an extra's requirement
            continue
        name = re.split(r"[=<>!~\[ ]", dep, maxsplit=1)[0].strip().lower()
        if name in RUNTIME_PACKAGES:
            pins[name] = dep.strip()
    for name in RUNTIME_PACKAGES:
        if name not in pins:
            pins[name] = f"{name}=={metadata.version(name)}"
    return "".join(f"{pins[n]}\n" for n in RUNTIME_PACKAGES)


def _pythonfmu_version() -> str:
    return metadata.version("pythonfmu")


def source_files(spec: FmuSpec) -> list[tuple[str, Path]]:
    """(name inside the FMU or build, path) of every file an FMU is built from."""
    out = [(spec.script, HERE / spec.script), ("build.py", Path(__file__).resolve()),
           ("native_build.py", HERE / "native_build.py"), ("native/hsv_fmi2.c", NATIVE_SOURCE)]
    out += [(f"hsv_fmu_support/{p.relative_to(SUPPORT_DIR).as_posix()}", p)
            for p in package_files(SUPPORT_DIR)]
    out += [(f"hsv_components/{p.relative_to(LIBRARY_DIR).as_posix()}", p)
            for p in package_files(LIBRARY_DIR)]
    return out


def source_hash(spec: FmuSpec) -> str:
    """SHA-256 over the sources of an FMU, the requirements and the PythonFMU version."""
    h = hashlib.sha256()
    for name, path in sorted(source_files(spec)):
        h.update(name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    h.update(b"requirements\0" + requirements_text().encode())
    h.update(b"pythonfmu\0" + _pythonfmu_version().encode())
    h.update(b"kernel cache\0" + (b"1" if _ships_kernels(spec) else b"0"))
    if _ships_kernels(spec):  # the library's kernel archives go in too (resources/kernel_archives)
        for archive in library_kernel_archives():
            h.update(archive.name.encode() + b"\0" + hashlib.sha256(archive.read_bytes()).digest())
    # not the Python version: the FMI library uses CPython's stable ABI, and an FMU built under
    # one supported Python runs under another (docs/fmus.md, "Python versions")
    return h.hexdigest()


#: the folder of the compiled kernels next to the FMUs (inside them: resources/KERNEL_CACHE_NAME)
_SHARED_KERNEL_CACHE = ".kernel_cache"
_warmed: dict[str, Path] | None = None
_current_archives: list[Path] | None = None


def _ships_kernels(spec: FmuSpec) -> bool:
    from hsv_components.jit import JIT_ENABLED
    return spec.kernels and JIT_ENABLED


def compiled_kernel_folders() -> dict[str, Path]:
    """Every model kernel compiled ahead of time for the x86-64 baseline CPU, once per process
    (:func:`hsv_components.analysis.kernels.warm_portable_kernels`: a child process, which loads
    them from the library's archive when it is current and compiles them otherwise); cache
    folder name -> its path (in ``<writable kernel cache>/portable``, else a temporary folder
    removed at exit; empty without numba).  Portable, so that an FMU built here runs its
    kernels without compiling on any x86-64 machine with the same Python version (and, through
    the archives of :func:`current_kernel_archives`, under the other supported Pythons)."""
    global _warmed
    if _warmed is None:
        from hsv_components import jit
        from hsv_components.analysis.kernels import warm_portable_kernels
        if not jit.JIT_ENABLED:
            _warmed = {}
            return _warmed
        root = jit.cache_status().directory
        if root is not None:
            portable = Path(root) / "portable"
        else:
            portable = Path(tempfile.mkdtemp(prefix="hsv-cosim-kernels-"))
            atexit.register(shutil.rmtree, portable, ignore_errors=True)
        res = warm_portable_kernels(portable)
        _warmed = {name: Path(res["cache"]) / name for name in res["folders"].values()
                   if (Path(res["cache"]) / name).is_dir()}
    return _warmed


def library_kernel_archives() -> list[Path]:
    """The library's kernel archives (``hsv_components/data/kernel_cache/cp*.tar.xz``, one per
    supported Python; see :func:`hsv_components.jit.library_kernel_archive`)."""
    from hsv_components import jit
    return sorted(Path(jit.LIBRARY_CACHE_DIR).glob("cp*.tar.xz"))


def current_kernel_archives() -> list[Path]:
    """The library's kernel archives that hold the kernels of the sources as they are (a stale
    one would only be a cache miss, and is left out of the FMUs); once per process, like
    :func:`compiled_kernel_folders` (reading them takes 0.2 s, and every kernel FMU asks)."""
    global _current_archives
    if _current_archives is None:
        from hsv_components.analysis.kernels import archive_folders, current_kernel_folders
        needed = current_kernel_folders()
        _current_archives = [a for a in library_kernel_archives() if archive_folders(a) == needed]
    return _current_archives


def _copy_kernel_folders(folders: dict[str, Path], dest: Path) -> None:
    """Copy the kernels' cache files (``*.nbi``, ``*.nbc``) into ``dest/<folder>``."""
    for name, src in folders.items():
        target = dest / name
        target.mkdir(parents=True, exist_ok=True)
        for f in sorted(src.iterdir()):
            if f.suffix in (".nbi", ".nbc") and f.is_file():
                shutil.copyfile(f, target / f.name)


def _share_kernels(dest_dir: Path, folders: dict[str, Path]) -> None:
    """The shipped kernels also in ``<dest_dir>/.kernel_cache`` (read-only kernel cache of the
    master: ``orchestration.run`` adds it), so that another user of the same FMU folder does
    not compile them for the scenario checks either."""
    shared = dest_dir / _SHARED_KERNEL_CACHE
    missing = {n: p for n, p in folders.items() if not (shared / n).is_dir()}
    if not missing:
        return
    tmp = dest_dir / f"{_SHARED_KERNEL_CACHE}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    _copy_kernel_folders(missing, tmp)
    shared.mkdir(exist_ok=True)
    for name in missing:
        try:
            os.rename(tmp / name, shared / name)  # a complete folder or none
        except OSError:  # another build was first
            pass
    shutil.rmtree(tmp, ignore_errors=True)


def shared_kernel_cache(fmu_dir: Path) -> Path:
    """``<fmu_dir>/.kernel_cache``: the kernels shipped in the FMUs of that folder."""
    return Path(fmu_dir) / _SHARED_KERNEL_CACHE


def _cache_file(fmu: Path) -> Path:
    return fmu.with_name(fmu.name + _CACHE_SUFFIX)


def _cached_hash(fmu: Path) -> str | None:
    try:
        return json.loads(_cache_file(fmu).read_text())["source_hash"]
    except (OSError, ValueError, KeyError):
        return None


def _stage(spec: FmuSpec, stage: Path) -> tuple[Path, list[Path]]:
    """Copy the script and the project files into ``stage``; (script, project files)."""
    script = stage / spec.script
    shutil.copy2(HERE / spec.script, script)
    project = []
    for pkg in (LIBRARY_DIR, SUPPORT_DIR):
        for p in package_files(pkg):
            target = stage / pkg.name / p.relative_to(pkg)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(p, target)
        project.append(stage / pkg.name)
    req = stage / "requirements.txt"
    req.write_text(requirements_text())
    project.append(req)
    kernels = compiled_kernel_folders() if _ships_kernels(spec) else {}
    if kernels:  # resources/kernel_cache: the compiled kernels (hsv_fmu_support.slave adds it)
        _copy_kernel_folders(kernels, stage / KERNEL_CACHE_NAME)
        project.append(stage / KERNEL_CACHE_NAME)
    archives = current_kernel_archives() if _ships_kernels(spec) else []
    if archives:  # resources/kernel_archives: the kernels for every supported Python
        (stage / KERNEL_ARCHIVES_NAME).mkdir()
        for a in archives:
            shutil.copyfile(a, stage / KERNEL_ARCHIVES_NAME / a.name)
        project.append(stage / KERNEL_ARCHIVES_NAME)
    manifest = stage / MANIFEST_NAME
    manifest.write_text(json.dumps({
        "model_identifier": spec.model_identifier, "source_hash": source_hash(spec),
        "pythonfmu": _pythonfmu_version(),
        **{f"{pkg.name}_sha256": package_hash(pkg) for pkg in (LIBRARY_DIR, SUPPORT_DIR)},
        "kernel_cache": sorted(kernels),
        "kernel_archives": [a.name for a in archives],
    }, indent=2) + "\n")
    project.append(manifest)
    return script, project


def build_fmu(spec: FmuSpec, dest_dir: str | Path | None = None, force: bool = False) -> BuildResult:
    """Build one FMU into ``dest_dir`` (default: :func:`default_fmu_dir`) unless its cached hash
    is current (see the module docstring)."""
    # hsv_components is imported from its home (module level), not from the staging copy:
    # numba caches compiled kernels by source path
    from pythonfmu.builder import FmuBuilder

    from .hsv_fmu_support.model_description import patch_fmu

    t0 = time.perf_counter()
    dest_dir = Path(dest_dir) if dest_dir is not None else default_fmu_dir()
    dest_dir.mkdir(parents=True, exist_ok=True)
    fmu = dest_dir / f"{spec.model_identifier}.fmu"
    digest = source_hash(spec)
    if not force and fmu.is_file() and _cached_hash(fmu) == digest:
        return BuildResult(fmu, False, time.perf_counter() - t0, digest)
    if _pythonfmu_is_an_fmus_copy():
        return _build_in_a_child(spec, dest_dir, digest, t0)
    saved_path = list(sys.path)  # PythonFMU's builder puts the staging folder on sys.path
    saved_modules = set(sys.modules)
    staging = ""
    try:
        with tempfile.TemporaryDirectory(prefix=f"hsv_fmu_{spec.model_identifier}_") as tmp:
            staging = str(Path(tmp).resolve())
            stage = Path(tmp) / "stage"
            stage.mkdir()
            script, project = _stage(spec, stage)
            built = FmuBuilder.build_FMU(script, dest=Path(tmp) / f"{spec.model_identifier}.fmu",
                                         project_files=project, **BUILD_OPTIONS)
            cls = getattr(sys.modules[script.stem], spec.model_identifier)
            de = cls.default_experiment
            patch_fmu(built, cls.VARIABLES, start_time=de.start_time, stop_time=de.stop_time,
                      step_size=de.step_size, tolerance=de.tolerance)
            install_library(built, build_library(dest_dir / ".native"))
            _validate(built)
            partial = fmu.with_name(fmu.name + ".partial")
            shutil.copyfile(built, partial)
            partial.replace(fmu)
            if _ships_kernels(spec):
                _share_kernels(dest_dir, compiled_kernel_folders())
    finally:
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules:  # the staged copies are gone
            mod = sys.modules.get(name)
            # only the staged copies: a project or virtual environment may itself live in the
            # temporary folder (a CI clone under /tmp), and popping its numba modules would make
            # numba register its types twice
            path = str(Path(getattr(mod, "__file__", "") or "").resolve()) if getattr(mod, "__file__", None) else ""
            if name == Path(spec.script).stem or name.split(".")[0] == "hsv_fmu_support" or \
                    (staging and path.startswith(staging)):
                sys.modules.pop(name, None)
    _cache_file(fmu).write_text(json.dumps({
        "source_hash": digest, "pythonfmu": _pythonfmu_version(), "script": spec.script,
        "built": time.strftime("%Y-%m-%dT%H:%M:%S%z")}, indent=2) + "\n")
    return BuildResult(fmu, True, time.perf_counter() - t0, digest)


def _pythonfmu_is_an_fmus_copy() -> bool:
    """Whether ``pythonfmu`` in this process is an FMU's copy (``resources/pythonfmu`` of an
    FMU loaded here: it has no ``resources/binaries``, so its builder writes FMUs without a
    library)."""
    mod = sys.modules.get("pythonfmu")
    if mod is None or not getattr(mod, "__file__", None):
        return False
    return not (Path(mod.__file__).parent / "resources" / "binaries").is_dir()


def _build_in_a_child(spec: FmuSpec, dest_dir: Path, digest: str, t0: float) -> BuildResult:
    """:func:`build_fmu` in a fresh process (``python -m fmus.build --only``): this one has
    loaded an FMU, whose copy of PythonFMU cannot build one."""
    fmu = dest_dir / f"{spec.model_identifier}.fmu"
    cmd = [sys.executable, "-m", "fmus.build", "-o", str(dest_dir), "--only", spec.model_identifier, "--force"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or _cached_hash(fmu) != digest:
        raise RuntimeError(f"{spec.model_identifier}: building it in a fresh process (this one has loaded an "
                           f"FMU, whose copy of PythonFMU cannot build) failed, exit {proc.returncode}:\n"
                           f"  {' '.join(cmd)}\n{(proc.stdout + proc.stderr).strip()[-3000:]}")
    return BuildResult(fmu, True, time.perf_counter() - t0, digest)


def _validate(fmu: Path) -> None:
    try:
        from fmpy.validation import validate_fmu
    except ImportError:  # fmpy is pinned in pyproject.toml; without it the check is skipped
        return
    problems = validate_fmu(str(fmu))
    if problems:
        raise RuntimeError(f"{fmu.name}: fmpy validate_fmu found {len(problems)} problem(s):\n  "
                           + "\n  ".join(problems))


def build_all(dest_dir: str | Path | None = None, force: bool = False) -> dict[str, Path]:
    """Build (or reuse from the cache) every FMU of :data:`FMUS` into ``dest_dir``.

    Returns
    -------
    dict
        model identifier (``"HsvTruthModelPlant"``, ``"HsvCdmPlant"``, ``"HsvActuator"``) ->
        path of the ``.fmu``.
    """
    return {s.model_identifier: build_fmu(s, dest_dir, force).path for s in FMUS}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hsv-cosim build-fmus", description=__doc__.splitlines()[0]
                                 + f": {', '.join(s.model_identifier for s in FMUS)}")
    ap.add_argument("-o", "--output", default=str(default_fmu_dir()),
                    help="destination folder (default: the per-user FMU cache, %(default)s)")
    ap.add_argument("--force", action="store_true", help="rebuild even if the cache is current")
    ap.add_argument("--only", action="append", choices=[s.model_identifier for s in FMUS], default=None,
                    metavar="MODEL_ID", help="build only this FMU (repeatable; default: all)")
    args = ap.parse_args(argv)
    from hsv_components import jit
    t0 = time.perf_counter()
    before = jit.compile_stats()
    said: list[bool] = []

    def announce() -> None:  # a cache miss only: the line says when compiling happens
        if not said:
            said.append(True)
            print("compiling the model kernels ahead of time (shipped in the FMUs)…", flush=True)
    remove = jit.on_compile(announce)
    try:
        for spec in FMUS:
            if args.only and spec.model_identifier not in args.only:
                continue
            r = build_fmu(spec, args.output, args.force)
            print(f"{spec.model_identifier:20s} {'built ' if r.rebuilt else 'cached'} {r.seconds:6.2f} s"
                  f"  {r.path}")
    finally:
        remove()
    after = jit.compile_stats()
    compiled = (f", of which {after.seconds - before.seconds:.2f} s compiling the model kernels"
                if after.count > before.count else "")
    print(f"total {time.perf_counter() - t0:.2f} s{compiled}")
    return 0



if __name__ == "__main__":
    raise SystemExit(main())
