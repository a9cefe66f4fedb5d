"""The progress bar of ``hsv-cosim run`` / ``campaign``: in place on a terminal, plain lines
elsewhere, with the fraction done, the caller's fields and the time left."""
from __future__ import annotations

import io

import pytest

from orchestration.progress import ProgressBar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_bar_is_redrawn_in_place():
    out = _Tty()
    bar = ProgressBar(100.0, unit="s", stream=out, width=10, interval_s=0.0)
    bar.update(25.0, "85.0x real time  h 0.01 s")
    bar.update(50.0, "85.0x real time  h 0.02 s")
    bar.close("stop time reached")
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\nstop time reached\n")
    assert "[##--------]  25.0%  25/100 s  85.0x real time  h 0.01 s" in text
    assert "[#####-----]  50.0%  50/100 s" in text and "left" in text


def test_in_a_log_one_plain_line_per_interval():
    out = io.StringIO()
    bar = ProgressBar(2200.0, unit="s", stream=out, log_interval_s=3600.0)
    bar.update(1.0, "a")        # the first update draws
    bar.update(2.0, "b")        # within the interval: skipped
    assert not bar.due()
    bar.update(3.0, "c", force=True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in out.getvalue()
    assert "1/2200 s  a  elapsed" in lines[0] and "  left " in lines[0]
    assert "3/2200 s  c" in lines[1]


def test_fraction_is_kept_in_0_1_and_a_start_offset_is_honoured():
    bar = ProgressBar(20.0, start=10.0, enabled=False)
    assert bar.fraction(15.0) == 0.5 and bar.fraction(5.0) == 0.0 and bar.fraction(30.0) == 1.0
    assert not bar.due()  # disabled: never draws


def test_a_bar_with_nothing_to_do_is_refused():
    with pytest.raises(ValueError, match="total=1.0 must be greater than start=1.0"):
        ProgressBar(1.0, start=1.0)


def test_no_time_left_is_guessed_from_the_first_moments():
    import io
    bar = ProgressBar(2200.0, stream=io.StringIO())
    assert bar.line(0.001).endswith("left …")  # 5e-7 of the run after a few microseconds
    bar.t0 -= 3.0  # three seconds in: an estimate
    assert not bar.line(0.001).endswith("left …")


def test_setup_steps_are_announced_with_their_duration():
    import io
    from orchestration.progress import setup_step
    out = io.StringIO()
    with setup_step("building the FMUs", stream=out):
        pass
    assert out.getvalue().startswith("building the FMUs… ") and out.getvalue().endswith(" s\n")
    quiet = io.StringIO()
    with setup_step("building the FMUs", enabled=False, stream=quiet):
        pass
    assert quiet.getvalue() == ""


def _fresh_kernel(tmp_path, monkeypatch, name: str):
    """A one-function kernel that has never been compiled, with its cache in ``tmp_path``."""
    import importlib.util

    from hsv_components import jit
    if not jit.JIT_ENABLED:
        pytest.skip("numba not available or HSV_COSIM_JIT=0")
    monkeypatch.setattr(jit, "_STATUS", jit.CacheStatus(str(tmp_path), str(tmp_path), ""))
    path = tmp_path / f"{name}.py"
    path.write_text("def scale(x):\n    return 3.0 * x + 1.0\n")
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return jit.compile_kernel([mod.scale], {}, tag=name)["scale"]


def test_a_setup_step_says_when_it_compiles_the_model_kernels_and_only_then(tmp_path, monkeypatch):
    from hsv_components import jit
    from orchestration.progress import COMPILING_NOTE, setup_step
    kernel = _fresh_kernel(tmp_path, monkeypatch, "progress_kernel")
    out = io.StringIO()
    before = jit.compile_stats()
    with setup_step("loading and initializing the FMUs", stream=out, kernels=True):
        assert kernel(2.0) == 7.0
    assert jit.compile_stats().count == before.count + 1
    text = out.getvalue()
    assert text.startswith(f"loading and initializing the FMUs… {COMPILING_NOTE}… ")
    assert text.endswith(" s in all\n") and " s compiling, " in text
    # compiled now: the same step again says nothing about compiling
    again = io.StringIO()
    with setup_step("loading and initializing the FMUs", stream=again, kernels=True):
        assert kernel(3.0) == 10.0
    assert COMPILING_NOTE not in again.getvalue() and "compiling" not in again.getvalue()
    assert again.getvalue().endswith(" s\n")


def test_a_run_claims_a_compilation_exactly_when_one_happened(hsv_fmu_dir, tmp_path, capsys):
    """``api.run_scenario`` (what ``hsv-cosim run`` calls): the progress output mentions the
    compilation if and only if the kernels' compile counter moved during the run."""
    from hsv_components import jit
    from orchestration import api
    from orchestration.progress import COMPILING_NOTE
    before = jit.compile_stats()
    api.run_scenario("trim_hold", tmp_path / "run", fmu_dir=hsv_fmu_dir, progress=True,
                     scenario__stop_time_s=0.5)
    compiled = jit.compile_stats().count > before.count
    err = capsys.readouterr().err
    assert (COMPILING_NOTE in err) == compiled, err
    assert "about 10 s" not in err  # no unconditional claim any more


_RUN_CHILD = """
import json, sys
from hsv_components import jit
from orchestration import api
api.run_scenario("trim_hold", sys.argv[1], fmu_dir=sys.argv[2], progress=True, scenario__stop_time_s=0.5)
print(json.dumps({"compiled": jit.compile_stats().count}))
"""


def _fresh_user_run(tmp_path, name: str, fmu_dir, library_kernels: bool = True) -> tuple[int, str]:
    """``_RUN_CHILD`` for a user with an empty home; (compilations, stderr).  Without
    ``library_kernels`` the library's archive of compiled kernels is off."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "HSV_COSIM_KERNEL_CACHE_PATH", "PYTHONPATH",
                        "HSV_COSIM_FMU_DIR")}
    for d in ("home", "tmp"):
        (tmp_path / f"{d}_{name}").mkdir()
    env.update(HOME=str(tmp_path / f"home_{name}"), TMPDIR=str(tmp_path / f"tmp_{name}"),
               PYTHONPATH=str(root), HSV_COSIM_LIBRARY_KERNELS="1" if library_kernels else "0")
    proc = subprocess.run([sys.executable, "-c", _RUN_CHILD, str(tmp_path / f"out_{name}"), str(fmu_dir)],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])["compiled"], proc.stderr


@pytest.mark.slow
def test_a_fresh_users_first_run_uses_the_kernels_compiled_at_the_fmu_build(hsv_fmu_dir, tmp_path):
    """A user with an empty home runs a scenario with FMUs built by someone else: the kernels
    compiled at the build (inside the FMUs and in ``<FMU folder>/.kernel_cache``) serve, nothing
    is compiled and nothing claims it.  Without ``.kernel_cache`` (and without the library's
    archive) the scenario check (the plant's trim, before any FMU loads) compiles, and its
    progress line says so."""
    import shutil

    from orchestration.progress import COMPILING_NOTE
    assert (hsv_fmu_dir / ".kernel_cache").is_dir()
    compiled, err = _fresh_user_run(tmp_path, "shared", hsv_fmu_dir, library_kernels=False)
    assert compiled == 0 and COMPILING_NOTE not in err, err
    bare = tmp_path / "fmus_without_shared_cache"
    shutil.copytree(hsv_fmu_dir, bare, ignore=shutil.ignore_patterns(".kernel_cache"))
    compiled, err = _fresh_user_run(tmp_path, "bare", bare, library_kernels=False)
    assert compiled > 0, err
    lines = [ln for ln in err.splitlines() if COMPILING_NOTE in ln]
    assert len(lines) == 1 and lines[0].startswith("checking the scenario"), err
    assert " s compiling, " in lines[0]


@pytest.mark.slow
def test_a_fresh_installs_first_run_builds_the_fmus_and_compiles_nothing(tmp_path):
    """The README's first command on a fresh machine: an empty home, no FMUs built.  The run
    builds the FMUs, and every kernel (the build's and the scenario check's) comes from the
    library's archive: no compilation, and no progress line claims one."""
    from orchestration.progress import COMPILING_NOTE
    compiled, err = _fresh_user_run(tmp_path, "install", tmp_path / "fmus_built_by_the_run")
    assert compiled == 0 and COMPILING_NOTE not in err and "compiling" not in err, err
    assert len(list((tmp_path / "fmus_built_by_the_run").glob("*.fmu"))) >= 3


@pytest.mark.slow
def test_trim_on_a_terminal_says_when_it_compiles_and_only_then(tmp_path):
    """``hsv-cosim trim`` with an empty kernel cache, its stderr a terminal (a pty): a line when
    the compilation starts, one with its time; the second time (cached) neither."""
    import os
    import pty
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "HSV_COSIM_KERNEL_CACHE_PATH", "PYTHONPATH",
                        "HSV_COSIM_FMU_DIR")}  # no built FMUs: their .kernel_cache would serve
    env.update(HOME=str(tmp_path), TMPDIR=str(tmp_path), PYTHONPATH=str(root),
               HSV_COSIM_LIBRARY_KERNELS="0")  # and no compiled kernels from the library's archive
    texts = []
    for _ in range(2):
        primary, secondary = pty.openpty()
        proc = subprocess.run([sys.executable, "-m", "orchestration.cli", "trim", "--mach", "8.89",
                               "--altitude-ft", "104007", "--json"], env=env, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=secondary, timeout=600)
        os.close(secondary)
        chunks = []
        while True:
            try:
                data = os.read(primary, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        os.close(primary)
        assert proc.returncode == 0
        texts.append(b"".join(chunks).decode())
    assert "hsv-cosim trim: compiling the model kernels (first use, cached afterwards)…" in texts[0]
    assert "hsv-cosim trim: compiled the model kernels in " in texts[0]
    assert "compil" not in texts[1], texts[1]
