"""Every compiled kernel of the library, compiled (or loaded from the cache) ahead of time.

:func:`warm_kernels` calls each kernel's entry points once with the argument types the models
use, so that numba compiles them now (the FMU build ships the cache files inside the FMUs,
``fmus/build.py``) rather than in a user's first run.  It sits in the top layer: it uses the
truth model, the design model and the controller.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Iterable

import numpy as np

from .. import jit
from ..control.limit_aware import Measurement, build_controller, controller_kernels
from ..design_model import cdm
from ..design_model.cdm_fit import fitted_cdm_model
from ..operating_points.trim import trim
from ..physics.truth_model import TruthModel
from ..state import StateIndex as S
from ..thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH

#: the kernels :func:`warm_kernels` knows
KERNEL_TAGS = ("truth_model", "cdm", "limit_aware")

#: what :func:`warm_portable_kernels` runs in its child process
_PORTABLE_CHILD = """
import json, sys
from hsv_components import jit
from hsv_components.analysis.kernels import warm_kernels
folders = warm_kernels()
print(json.dumps({"python": list(sys.version_info[:2]), "folders": folders,
                  "cache": jit.cache_status().directory, "compiled": jit.compile_stats().count,
                  "compile_s": jit.compile_stats().seconds}))
"""


def warm_kernels(tags: Iterable[str] = KERNEL_TAGS) -> dict[str, str]:
    """Compile (or load from the cache) every kernel of the truth model, the CDM and/or the IMC
    controller (``tags``, of :data:`KERNEL_TAGS`; ``limit_aware``: the thesis's law and the
    limit-aware step, one kernel) with the argument types the models use: trims at the
    default condition (thesis Table 4.2), then one call of each derivative and integrator (and
    of the truth model's coupling-error estimate) and of each of the controller's entry points (the FMU's step, the reference's right-hand side,
    the thesis law's evaluation).  ``fmus/build.py`` calls it to ship the cache inside the FMUs.

    Parameters
    ----------
    tags : iterable of str, optional
        Kernels to warm, of :data:`KERNEL_TAGS` (default: all).

    Returns
    -------
    dict of str to str
        Tag -> cache folder (:data:`hsv_components.jit.KERNEL_FOLDERS`); empty without numba.

    Raises
    ------
    ValueError
        For a tag that is not in :data:`KERNEL_TAGS`.
    """
    tags = tuple(tags)
    bad = [t for t in tags if t not in KERNEL_TAGS]
    if bad:
        raise ValueError(f"warm_kernels: unknown kernel(s) {bad}; allowed: {list(KERNEL_TAGS)}")
    if not jit.JIT_ENABLED:
        return {}
    mach, altitude_m = NOMINAL_MACH, NOMINAL_ALTITUDE_M
    if "truth_model" in tags or "limit_aware" in tags:  # the controller is warmed at this trim
        model = TruthModel()
        tr = trim(model, mach=mach, altitude_m=altitude_m, gamma_rad=0.0)
    if "truth_model" in tags:
        model.loads(tr.state, tr.input)
        model.derivatives(0.0, tr.state, tr.input)
        model.advance(tr.state, tr.input, 0.01)
        model.advance_adaptive(tr.state, tr.input, 0.01)
        model.hold_error(tr.state, tr.input, tr.input, 0.01)  # the coupling-error estimate
    if "cdm" in tags:
        design = fitted_cdm_model()
        speed_of_sound_m_s = design.atmosphere_state(altitude_m)[3]
        ct = cdm.trim_cdm(design, mach * speed_of_sound_m_s, altitude_m, 0.0)
        x, u = np.asarray(ct.x, dtype=float), np.asarray(ct.u, dtype=float)
        cdm.cdm_derivatives(0.0, x, u, design)
        cdm.cdm_advance(design, x, u, 0.01)
        cdm.cdm_advance_adaptive(design, x, u, 0.01)
    if "limit_aware" in tags:
        x = tr.state
        meas = Measurement(mach, 0.0, float(x[S.ALPHA]), 0.0, altitude_m,
                           (float(x[S.ETA1]), float(x[S.ETA2]), float(x[S.ETA3])),
                           float(tr.input[0]), float(tr.input[1]))
        law = build_controller({})
        law.initialize(meas, mach, 0.0)
        law.step_vector(mach, 0.0, meas.alpha_rad, 0.0, altitude_m, *meas.eta_m, meas.elevator_rad,
                        meas.fuel_air_ratio, mach, 0.0, 0.01)
        law.advance(meas, mach, 0.0, 0.01)
        law.rhs(meas, mach, 0.0)
        build_controller({"limit_aware": False}).evaluate(mach, 0.0, meas.alpha_rad, 0.0, altitude_m, meas.eta_m,
                                                         mach, 0.0, phi_measured=meas.fuel_air_ratio)
    return {t: jit.KERNEL_FOLDERS[t] for t in tags if t in jit.KERNEL_FOLDERS}


def warm_portable_kernels(cache_dir, python: str = sys.executable, use_library_cache: bool = True,
                          timeout_s: float = 1800.0) -> dict:
    """:func:`warm_kernels` in a child process whose kernels are portable: compiled for the
    x86-64 baseline (numba's ``NUMBA_CPU_NAME=generic``, no CPU features; the same speed as
    this machine's code on the truth model, ``benchmarks/bench_kernel.py``) into the kernel cache
    ``cache_dir``, so that the cache serves any x86-64 machine (an FMU built here, the library's
    archive).  The child finds the kernels already in the library's archive
    (:func:`hsv_components.jit.library_kernel_cache`) unless ``use_library_cache`` is False.

    Parameters
    ----------
    cache_dir : path-like
        The kernel cache to write (``NUMBA_CACHE_DIR`` of the child); created.
    python : str, optional
        The interpreter of the child (its Python version names the cache files); it must import
        this library and its pinned dependencies.
    use_library_cache : bool, optional
        Whether the child may load the kernels from the library's archive (False: a fresh compile).
    timeout_s : float, optional
        Limit on the child's run [s].

    Returns
    -------
    dict
        ``python`` ([major, minor]), ``folders`` (tag -> cache folder name), ``cache`` (the
        folder written), ``compiled`` (compilations) and ``compile_s`` (their seconds).

    Raises
    ------
    RuntimeError
        If the child fails; the message holds the end of its error output.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    use_library_cache = use_library_cache and jit.library_cache_enabled()  # off here: off there
    held = set(archive_folders(jit.library_kernel_archive())) if use_library_cache else set()
    if not all(f in held or (cache_dir / f).is_dir() for f in current_kernel_folders()):
        jit.announce_compile()  # the child will compile (its own events are not seen here)
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", jit.CACHE_PATH_ENV, "NUMBA_CACHE_DIR")}
    library_root = str(Path(__file__).resolve().parents[2])  # the folder that holds hsv_components
    env.update(NUMBA_CPU_NAME=jit.PORTABLE_CPU_NAME, NUMBA_CPU_FEATURES="", NUMBA_CACHE_DIR=str(cache_dir),
               PYTHONPATH=os.pathsep.join(p for p in (library_root, env.get("PYTHONPATH", "")) if p))
    env[jit.LIBRARY_CACHE_ENV] = "1" if use_library_cache else "0"
    if os.sep in python:  # a path: the child runs in cache_dir, so not relative to here
        python = os.path.abspath(python)
    proc = subprocess.run([python, "-c", _PORTABLE_CHILD], env=env, capture_output=True, text=True,
                          timeout=timeout_s, cwd=str(cache_dir))
    if proc.returncode != 0:
        raise RuntimeError(f"warm_portable_kernels: {python} exited with {proc.returncode}:\n"
                           f"{proc.stderr[-3000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    jit.record_child_compile(res["compiled"], res["compile_s"])
    return res


def current_kernel_folders() -> list[str]:
    """The kernel cache folder names (``<tag>-<digest>``, the digest of each kernel's sources as
    they are) of every kernel of :data:`KERNEL_TAGS`; empty without numba.

    Returns
    -------
    list of str
        Sorted folder names.
    """
    if not jit.JIT_ENABLED:
        return []
    TruthModel()  # each kernel is named when it is set up (compiled on first call only; the
    controller_kernels()  # CDM's on import)
    return sorted(jit.KERNEL_FOLDERS[t] for t in KERNEL_TAGS)


def archive_folders(archive) -> list[str]:
    """The kernel folders in one of the library's kernel archives
    (:func:`hsv_components.jit.library_kernel_archive`); empty if it is missing or unreadable.

    Parameters
    ----------
    archive : path-like
        A ``.tar.xz`` kernel archive.

    Returns
    -------
    list of str
        Sorted top-level folder names.
    """
    import tarfile  # lazy: only the build and the archive tool read archives
    try:
        with tarfile.open(archive, "r:xz") as tar:
            return sorted({m.name.split("/")[0] for m in tar.getmembers()})
    except (OSError, EOFError, tarfile.TarError, ValueError):
        return []
