"""Run-time environment of an hsv-cosim FMU inside the importing process.

Two things happen when an FMU's copy of :mod:`hsv_fmu_support` is imported (before anything
imports ``hsv_components``):

1. **A stable home for the library** (:func:`use_stable_library_copy`).  An importer such as
   ``fmpy.simulate_fmu`` unzips the FMU to a fresh temporary folder every time, so Python
   would byte-compile ``hsv_components`` again at every load.  (The compiled model kernels do
   not depend on this any more: their cache is keyed by the sources' content, see 2.)  So the
   FMU copies its ``resources/hsv_components`` once to
   ``~/.cache/hsv-cosim/fmu-library/<content hash>/hsv_components`` and imports it from there;
   the next load (any unzip folder, any process) finds its byte code.  The folder name is the
   SHA-256 of the library files (from the build manifest), so FMUs built from other sources
   get their own copy.  ``HSV_COSIM_FMU_LIBRARY_CACHE=0`` turns this off (the FMU then imports
   its ``resources/`` copy); ``HSV_COSIM_FMU_LIBRARY_DIR`` moves the folder.  Any failure
   (read-only home) falls back to ``resources/``.
2. **The compiled kernels shipped in the FMU** (:func:`use_shipped_kernel_cache`):
   ``fmus/build.py`` compiles the model kernels at build time and puts numba's cache files in
   ``resources/kernel_cache``; each slave adds that folder to the read-only kernel caches of
   :mod:`hsv_components.jit` (keyed by the sources' content, so the unzip folder does not
   matter), so a first load on a machine with the build's CPU and Python does not compile, even
   with an unwritable home.
3. **Shared-package check** (:func:`shared_package_mismatches`): all PythonFMU FMUs in a process
   share one ``sys.modules``, so the first FMU's ``hsv_components`` and ``hsv_fmu_support`` are
   used by all.  Each slave compares the loaded packages with its own build manifest and logs
   a warning naming both when they differ (FMUs from different builds in one process).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
from pathlib import Path

#: file written into every FMU's resources/ by fmus/build.py
MANIFEST_NAME = "hsv_fmu_manifest.json"
PACKAGES = ("hsv_components", "hsv_fmu_support")
_OFF = ("0", "false", "no", "off")


def package_files(folder: Path) -> list[Path]:
    """The files of a package that go into an FMU: ``*.py`` and ``data/*.json``, no caches."""
    files = [p for p in folder.rglob("*.py") if "__pycache__" not in p.parts]
    data = folder / "data"
    files += sorted(data.glob("*.json")) if data.is_dir() else []
    return sorted(files)


def package_hash(folder: Path) -> str:
    """SHA-256 over the relative names and contents of :func:`package_files`."""
    h = hashlib.sha256()
    for p in package_files(folder):
        h.update(p.relative_to(folder).as_posix().encode() + b"\0" + hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


def read_manifest(resources: Path) -> dict | None:
    try:
        return json.loads((Path(resources) / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return None


def library_cache_root() -> Path:
    return Path(os.environ.get("HSV_COSIM_FMU_LIBRARY_DIR")
                or Path.home() / ".cache" / "hsv-cosim" / "fmu-library")


def use_stable_library_copy(resources: Path) -> Path | None:
    """Put a content-addressed copy of ``resources/hsv_components`` first on ``sys.path``.

    Returns the folder added to ``sys.path``, or None when nothing was done (the library is
    already imported, no manifest, switched off, or the copy failed).
    """
    if "hsv_components" in sys.modules:
        return None
    if os.environ.get("HSV_COSIM_FMU_LIBRARY_CACHE", "1").strip().lower() in _OFF:
        return None
    manifest = read_manifest(resources)
    source = Path(resources) / "hsv_components"
    if manifest is None or not source.is_dir():
        return None
    try:
        target = library_cache_root() / manifest["hsv_components_sha256"][:24]
        if not (target / "hsv_components" / "__init__.py").is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.parent / f".{target.name}.{os.getpid()}.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.copytree(source, tmp / "hsv_components",
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            try:
                os.rename(tmp, target)  # atomic: a complete copy or none
            except OSError:  # another process was first
                shutil.rmtree(tmp, ignore_errors=True)
        if not (target / "hsv_components" / "__init__.py").is_file():
            return None
    except (OSError, KeyError, TypeError):
        return None
    sys.path.insert(0, str(target))
    return target


def shared_package_mismatches(resources: Path) -> list[str]:
    """Messages for each shared package whose loaded copy differs from this FMU's build."""
    manifest = read_manifest(resources)
    if manifest is None:
        return []
    out = []
    for name in PACKAGES:
        mod = sys.modules.get(name)
        expected = manifest.get(f"{name}_sha256")
        if mod is None or expected is None or not getattr(mod, "__file__", None):
            continue
        folder = Path(mod.__file__).resolve().parent
        if folder == (Path(resources) / name).resolve():
            continue
        if folder.parent.name == expected[:24]:  # the stable copy of this very content
            continue
        other = read_manifest(folder.parent)
        loaded = other.get(f"{name}_sha256") if other else None
        if loaded is None:
            loaded = package_hash(folder)
        if loaded != expected:
            out.append(f"package {name} is already loaded from {folder} (sha256 {loaded[:12]}),"
                       f" which differs from this FMU's copy (sha256 {expected[:12]}) in"
                       f" {Path(resources) / name}: FMUs from different builds share one interpreter"
                       " and the first copy wins; rebuild all FMUs together (fmus/build.py)")
    return out


#: the folder of compiled kernels inside resources/ (fmus/build.py)
KERNEL_CACHE_NAME = "kernel_cache"


#: the folder of the library's kernel archives inside resources/ (one per supported Python)
KERNEL_ARCHIVES_NAME = "kernel_archives"


def use_shipped_kernel_cache(resources: Path) -> list[str]:
    """Add ``resources/kernel_cache`` (the build Python's kernels) and the kernel archive of the
    running Python in ``resources/kernel_archives`` (unpacked once into the writable cache), if
    the FMU has them, to the read-only kernel caches of :mod:`hsv_components.jit`; returns the
    warnings to log (the writable cache's fallback)."""
    folder = Path(resources) / KERNEL_CACHE_NAME
    major, minor = sys.version_info[:2]
    archive = Path(resources) / KERNEL_ARCHIVES_NAME / f"cp{major}{minor}.tar.xz"
    if not folder.is_dir() and not archive.is_file():
        return []
    from hsv_components import jit
    if not jit.JIT_ENABLED:
        return []
    if folder.is_dir():
        jit.add_kernel_cache_dir(folder)
    if archive.is_file():
        unpacked = jit.unpack_kernel_archive(archive)
        if unpacked is not None:
            jit.add_kernel_cache_dir(unpacked)
    message = jit.cache_status().message
    return [message] if message else []
