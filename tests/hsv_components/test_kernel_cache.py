"""The kernel cache (hsv_components.jit): keyed by the sources' content, read-only caches
(shipped in the FMUs), a fallback when the home cannot be written, the compile record.

Each case that needs an empty cache runs in a fresh process with its own home, cache and
temporary folder (nothing on this machine's caches is used); compilation is observed through
the kernels' numba dispatchers (``stats.cache_hits`` / ``cache_misses``) and
``jit.compile_stats()``, never through wall time.  The CDM's derivative kernel is the one
compiled (about 1 s cold); the truth model's kernels follow the same code.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hsv_components import jit
from hsv_components.analysis import kernels

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not available or HSV_COSIM_JIT=0")

#: the CDM derivative once, then what the process compiled and where the cache is
CHILD = textwrap.dedent("""
    import json, numpy as np
    from hsv_components.design_model import cdm
    from hsv_components import jit
    from hsv_components.design_model.cdm_fit import fitted_cdm_model
    x = np.array([2700.0, 0.035, 0.0, 31700.0, 0.035, 0, 0, 0, 0, 0, 0])
    fast = cdm.cdm_derivatives(0.0, x, [0.186, 0.748], fitted_cdm_model())
    slow = np.empty(11)
    cdm.cdm_derivatives_flat(fitted_cdm_model()._k, list(x), [0.186, 0.748], slow)
    d = cdm.CDM_KERNEL["cdm_derivatives_flat"]
    st = jit.cache_status()
    print(json.dumps({"compiled": jit.compile_stats().count,
                      "hits": sum(d.stats.cache_hits.values()),
                      "misses": sum(d.stats.cache_misses.values()),
                      "same": bool(np.array_equal(fast, slow)), "directory": st.directory,
                      "message": st.message, "folder": jit.KERNEL_FOLDERS["cdm"],
                      "library": cdm.__file__}))
""")


def _run(tmp_path: Path, name: str, library: Path = ROOT, child: str = CHILD,
         **env_extra) -> tuple[dict, list[str]]:
    """``child`` in a fresh process importing ``library``'s hsv_components; (result, stderr
    lines).  The library's archive of compiled kernels is off unless ``env_extra`` turns it on
    (``HSV_COSIM_LIBRARY_KERNELS="1"``): these cases are about what a compile leaves behind."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", jit.CACHE_PATH_ENV, "PYTHONPATH",
                        "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES")}
    env[jit.LIBRARY_CACHE_ENV] = "0"
    home = tmp_path / f"home_{name}"
    home.mkdir(exist_ok=True)
    tmp = tmp_path / f"tmp_{name}"
    tmp.mkdir(exist_ok=True)
    env.update(HOME=str(home), TMPDIR=str(tmp), PYTHONPATH=str(library))
    env.update({k: str(v) for k, v in env_extra.items()})
    proc = subprocess.run([sys.executable, "-c", child], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr.splitlines()


def _copy_library(dest: Path) -> Path:
    shutil.copytree(ROOT / "hsv_components", dest / "hsv_components",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return dest


@pytest.mark.slow
def test_a_copy_of_the_library_elsewhere_loads_the_kernels_without_compiling(tmp_path):
    """The cache is keyed by the sources' content, not their path: an FMU's copy of the library
    in a fresh unzip folder finds what the installed package compiled (and vice versa)."""
    cache = tmp_path / "cache"
    first, _ = _run(tmp_path, "first", NUMBA_CACHE_DIR=cache)
    assert first["compiled"] >= 1 and first["misses"] == 1 and first["same"]
    assert (cache / first["folder"]).is_dir()
    elsewhere = _copy_library(tmp_path / "unzipped_somewhere")
    second, _ = _run(tmp_path, "second", library=elsewhere, NUMBA_CACHE_DIR=cache)
    assert second["library"].startswith(str(elsewhere))
    assert second["compiled"] == 0 and second["hits"] == 1 and second["misses"] == 0
    assert second["same"]


@pytest.mark.slow
def test_a_read_only_shipped_cache_is_used_and_copied_into_the_empty_user_cache(tmp_path):
    shipped = tmp_path / "shipped"
    first, _ = _run(tmp_path, "build", NUMBA_CACHE_DIR=shipped)
    assert first["compiled"] >= 1
    user = tmp_path / "user_cache"
    os.chmod(shipped / first["folder"], 0o555)  # read-only, as inside an installed FMU
    try:
        res, _ = _run(tmp_path, "user", NUMBA_CACHE_DIR=user, HSV_COSIM_KERNEL_CACHE_PATH=shipped)
    finally:
        os.chmod(shipped / first["folder"], 0o755)
    assert res["compiled"] == 0 and res["hits"] == 1 and res["same"]
    assert res["directory"] == str(user)
    assert sorted(p.suffix for p in (user / first["folder"]).iterdir()) == [".nbc", ".nbi"]


@pytest.mark.slow
def test_an_unwritable_home_falls_back_to_a_private_temp_cache_and_compiles_once(tmp_path):
    """HOME below a regular file (so that not even root can create it): a one-line warning
    names both folders, and the second process does not compile again."""
    (tmp_path / "a_file").write_text("")
    blocked = tmp_path / "a_file" / "home"
    runs = []
    for name in ("first", "second"):
        res, err = _run(tmp_path, "shared", HOME=blocked)
        runs.append(res)
        warning = [ln for ln in err if "kernel cache" in ln]
        assert len(warning) == 1, err
        assert str(blocked / ".cache" / "hsv-cosim" / "numba") in warning[0]
        assert f"using {res['directory']} instead" in warning[0]
    fallback = Path(runs[0]["directory"])
    assert fallback.parent == tmp_path / "tmp_shared" and fallback.name.startswith("hsv-cosim-numba-")
    assert oct(fallback.stat().st_mode & 0o777) == "0o700"
    assert runs[0]["compiled"] >= 1 and runs[1]["compiled"] == 0 and runs[1]["hits"] == 1
    assert runs[1]["same"]


@pytest.mark.slow
def test_an_unwritable_home_with_a_shipped_cache_does_not_compile_even_once(tmp_path):
    """What an FMU load with an unwritable home does: the cache shipped in the FMU serves."""
    shipped = tmp_path / "shipped"
    built, _ = _run(tmp_path, "build", NUMBA_CACHE_DIR=shipped)
    assert built["compiled"] >= 1
    (tmp_path / "a_file").write_text("")
    for name in ("first", "second"):
        res, err = _run(tmp_path, name, HOME=tmp_path / "a_file" / "home",
                        HSV_COSIM_KERNEL_CACHE_PATH=shipped)
        assert res["compiled"] == 0 and res["hits"] == 1 and res["same"], name
        assert sum("kernel cache" in ln for ln in err) == 1, err


def test_a_temp_folder_others_could_write_is_refused(tmp_path, monkeypatch):
    """The cache holds pickled machine code: a fallback folder that another user could have
    planted, or that others can write, is not used."""
    import tempfile
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)  # gettempdir() reads TMPDIR again
    path, why = jit._private_temp_dir()
    assert path == str(tmp_path / f"hsv-cosim-numba-{os.getuid()}") and why == ""
    os.chmod(path, 0o777)
    refused, why = jit._private_temp_dir()
    assert refused is None and "closed to others" in why
    os.chmod(path, 0o700)


def test_the_digest_does_not_depend_on_where_the_library_is(tmp_path):
    import importlib.util

    def load(folder: Path):
        folder.mkdir()
        (folder / "kmod.py").write_text("def f(x):\n    return 2.0 * x\n")
        spec = importlib.util.spec_from_file_location("kmod", folder / "kmod.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    a, b = load(tmp_path / "a"), load(tmp_path / "b")
    assert jit._sources_digest([a.f], full=True) == jit._sources_digest([b.f], full=True)
    (tmp_path / "b" / "kmod.py").write_text("def f(x):\n    return 3.0 * x\n")
    assert jit._sources_digest([a.f], full=True) != jit._sources_digest([b.f], full=True)


def test_warm_kernels_names_an_unknown_kernel():
    with pytest.raises(ValueError, match=r"unknown kernel\(s\) \['cmd'\]; allowed: \['truth_model', 'cdm', 'limit_aware'\]"):
        kernels.warm_kernels(("truth_model", "cmd"))


# ------------------------------------------------------------------ the library's archive
#: every kernel once, then what the process compiled and where the kernels came from
WARM_ALL = textwrap.dedent("""
    import json
    from hsv_components import jit
    from hsv_components.analysis.kernels import warm_kernels
    from hsv_components.design_model import cdm
    warm_kernels()
    d = cdm.CDM_KERNEL["cdm_derivatives_flat"]
    print(json.dumps({"compiled": jit.compile_stats().count, "library": jit.library_kernel_cache(),
                      "hits": sum(d.stats.cache_hits.values()), "directory": jit.cache_status().directory}))
""")


def test_library_kernel_archives_are_current():
    """The library ships its kernels compiled, one archive per supported Python, each holding
    the kernels of the sources as they are (the folder names carry the sources' digest).  After
    a kernel source is edited this fails until the archives are compiled again."""
    from hsv_components.analysis.kernels import archive_folders, current_kernel_folders
    needed = current_kernel_folders()
    fix = "run: python -m orchestration.tools.ship_kernels (compiles them for 3.11, 3.12 and 3.13)"
    for minor in (11, 12, 13):  # requires-python = ">=3.11,<3.14"
        archive = Path(jit.library_kernel_archive((3, minor)))
        assert archive.is_file(), f"{archive} is missing; {fix}"
        held = archive_folders(archive)
        assert held == needed, f"{archive.name} holds {held}, the sources need {needed}; {fix}"


@pytest.mark.slow
def test_a_fresh_home_loads_every_kernel_from_the_library_archive(tmp_path):
    """A fresh install's first use: every kernel of warm_kernels comes from the library's
    archive (compiled for the x86-64 baseline, loaded on this CPU), nothing is compiled, and
    the second process finds them in its own cache."""
    first, err = _run(tmp_path, "lib", child=WARM_ALL, HSV_COSIM_LIBRARY_KERNELS="1")
    assert first["compiled"] == 0, err[-20:]
    assert first["library"] is not None and Path(first["library"]).parent == Path(first["directory"])
    assert first["hits"] == 1
    second, _ = _run(tmp_path, "lib", child=WARM_ALL, HSV_COSIM_LIBRARY_KERNELS="1")
    assert second["compiled"] == 0 and second["hits"] == 1


@pytest.mark.slow
def test_a_damaged_library_archive_costs_a_compile_and_one_warning(tmp_path):
    elsewhere = _copy_library(tmp_path / "copy")
    archive = Path(jit.library_kernel_archive()).relative_to(ROOT)
    (elsewhere / archive).write_bytes(b"not an xz archive")
    res, err = _run(tmp_path, "damaged", library=elsewhere, HSV_COSIM_LIBRARY_KERNELS="1")
    warning = [ln for ln in err if "cannot be read" in ln]
    assert len(warning) == 1 and str(elsewhere / archive) in warning[0], err
    assert "the kernels are compiled instead" in warning[0]
    assert res["compiled"] >= 1 and res["same"]


def test_a_damaged_kernel_archive_is_reported_once_per_process(tmp_path, capsys):
    """Every FMU instance asks for its archive: a damaged one is a miss each time, and one
    warning line names it (not one per instance); a good one is unpacked once, into a
    complete folder whose kernel folders are the archive's."""
    from hsv_components.analysis.kernels import archive_folders
    bad = tmp_path / "cp3xx.tar.xz"
    bad.write_bytes(b"\xfd7zXZ\x00 truncated")
    assert jit.unpack_kernel_archive(bad) is None
    assert jit.unpack_kernel_archive(bad) is None
    err = capsys.readouterr().err.splitlines()
    assert len([ln for ln in err if str(bad) in ln and "cannot be read" in ln]) == 1, err
    good = Path(jit.library_kernel_archive())
    first = jit.unpack_kernel_archive(good)
    assert first is not None and jit.unpack_kernel_archive(good) == first
    assert sorted(p.name for p in Path(first).iterdir()) == archive_folders(good)
