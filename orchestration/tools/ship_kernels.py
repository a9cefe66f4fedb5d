"""``python -m orchestration.tools.ship_kernels``: compile the model kernels for the library's
archive, so that a fresh install compiles nothing (issue 13, part 5).

For each Python given (default: 3.11, 3.12 and 3.13) a child process compiles every kernel
(:func:`hsv_components.analysis.kernels.warm_portable_kernels`, a fresh compile: the archive in
place is not used) for the x86-64 baseline CPU, and the cache folders are packed into
``hsv_components/data/kernel_cache/cp<major><minor>.tar.xz`` (:func:`pack`: sorted members, no
time stamps or owners, xz; the cache files themselves hold memory addresses in type names, so
two compiles differ in bytes, not in code).  ``--check`` compiles nothing:
it says whether each archive holds the kernels of the sources as they are (the folder names
carry the digest of every kernel's sources) and exits 1 if one does not.

Run it after editing a kernel's source (the test ``test_library_kernel_archives_are_current``
fails until then)::

    python -m orchestration.tools.ship_kernels

compiles for 3.11, 3.12 and 3.13 (about 30 s each): this interpreter for its own version, and
for the others a virtual environment made once (``--venv-dir``, default
``~/.cache/hsv-cosim/ship-kernels``) from ``python3.X`` on PATH or a pyenv install, with the
pins of numpy, scipy, numba and llvmlite from ``pyproject.toml``.  ``--python`` takes a version
or the path of an interpreter that imports those pins.
"""
from __future__ import annotations

import argparse
import glob
import io
import json
import lzma
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from hsv_components import jit
from hsv_components.analysis.kernels import archive_folders, current_kernel_folders, warm_portable_kernels

ROOT = Path(__file__).resolve().parents[2]
#: the Pythons of requires-python in pyproject.toml, one archive each
SUPPORTED_PYTHONS = ("3.11", "3.12", "3.13")


def pack(cache_dir: Path, folders: list[str], archive: Path) -> int:
    """Pack ``cache_dir/<folder>/*.nbi|*.nbc`` of each folder into ``archive``, reproducibly.

    Parameters
    ----------
    cache_dir : path-like
        The kernel cache the folders are in.
    folders : list of str
        The folder names to pack.
    archive : path-like
        The ``.tar.xz`` to write (replaced).

    Returns
    -------
    int
        Its size [bytes].
    """
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for folder in sorted(folders):
            files = sorted(p for p in (Path(cache_dir) / folder).iterdir() if p.suffix in (".nbi", ".nbc"))
            if not files:
                raise FileNotFoundError(f"{Path(cache_dir) / folder}: no cache files")
            for p in [None, *files]:
                info = tarfile.TarInfo(folder if p is None else f"{folder}/{p.name}")
                info.mtime, info.uid, info.gid, info.uname, info.gname = 0, 0, 0, "", ""
                if p is None:
                    info.type, info.mode = tarfile.DIRTYPE, 0o755
                    tar.addfile(info)
                else:
                    data = p.read_bytes()
                    info.size, info.mode = len(data), 0o644
                    tar.addfile(info, io.BytesIO(data))
    data = lzma.compress(buf.getvalue(), format=lzma.FORMAT_XZ, preset=9 | lzma.PRESET_EXTREME)
    archive = Path(archive)
    archive.parent.mkdir(parents=True, exist_ok=True)
    tmp = archive.with_name(archive.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(archive)
    return len(data)


def check(folders: list[str]) -> list[str]:
    """Each archive's state against the sources: a line per archive, ``OK`` or what is wrong.

    Parameters
    ----------
    folders : list of str
        The current kernel folders (:func:`current_kernel_folders`).

    Returns
    -------
    list of str
        One line per archive in :data:`hsv_components.jit.LIBRARY_CACHE_DIR`, the stale ones
        starting with ``STALE``.
    """
    lines = []
    for archive in sorted(Path(jit.LIBRARY_CACHE_DIR).glob("cp*.tar.xz")):
        held = archive_folders(archive)
        if held == folders:
            lines.append(f"OK     {archive.name}: {', '.join(held)}")
        else:
            lines.append(f"STALE  {archive.name}: holds {', '.join(held)}; the sources need {', '.join(folders)}")
    return lines or [f"STALE  no archive in {jit.LIBRARY_CACHE_DIR}"]


#: the packages the kernels need, pinned in pyproject.toml (what a version's build environment gets)
KERNEL_PACKAGES = ("numpy", "scipy", "numba", "llvmlite")


def pinned_requirements(pyproject: Path = ROOT / "pyproject.toml") -> list[str]:
    """The pins of :data:`KERNEL_PACKAGES` in ``pyproject.toml`` (``name==version``).

    Parameters
    ----------
    pyproject : path-like, optional
        The project file.

    Returns
    -------
    list of str
        One requirement per package.

    Raises
    ------
    ValueError
        If a package is not pinned exactly there.
    """
    import tomllib
    deps = tomllib.loads(Path(pyproject).read_text())["project"]["dependencies"]
    pins = {d.split("==")[0].strip().lower(): d.strip() for d in deps if "==" in d}
    missing = [p for p in KERNEL_PACKAGES if p not in pins]
    if missing:
        raise ValueError(f"{pyproject}: {missing} not pinned with == in [project] dependencies")
    return [pins[p] for p in KERNEL_PACKAGES]


def find_interpreter(version: str) -> str | None:
    """An interpreter of ``version`` (``"3.12"``): ``python3.12`` on PATH, else a pyenv install.

    Parameters
    ----------
    version : str
        ``major.minor``.

    Returns
    -------
    str or None
        Its path, or None if the machine has none that runs.
    """
    candidates = [shutil.which(f"python{version}")]
    candidates += sorted(glob.glob(str(Path.home() / ".pyenv" / "versions" / f"{version}.*" / "bin" / f"python{version}")))
    for cand in candidates:
        if cand and subprocess.run([cand, "-c", "import venv"], capture_output=True).returncode == 0:
            return cand
    return None


def build_environment(version: str, root: Path) -> str:
    """A virtual environment of Python ``version`` under ``root`` with the pinned kernel
    packages (:func:`pinned_requirements`), made once; its interpreter.

    Parameters
    ----------
    version : str
        ``major.minor``.
    root : path-like
        Folder of the environments (one per version).

    Returns
    -------
    str
        The environment's ``python``.

    Raises
    ------
    SystemExit
        If the machine has no such interpreter, or pip fails (its output is shown).
    """
    base = find_interpreter(version)
    if base is None:
        raise SystemExit(f"python{version}: not on this machine (PATH or ~/.pyenv/versions); give"
                         " --python PATH to an interpreter of that version with the pinned packages")
    venv = Path(root) / f"py{version}"
    python = venv / "bin" / "python"
    reqs = pinned_requirements()
    stamp = venv / "hsv-requirements.txt"
    if not (python.exists() and stamp.is_file() and stamp.read_text().split() == reqs):
        subprocess.run([base, "-m", "venv", "--clear", str(venv)], check=True)
        proc = subprocess.run([str(python), "-m", "pip", "install", "--quiet", *reqs], capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"pip install {' '.join(reqs)} under {python} failed:\n{proc.stderr[-3000:]}")
        stamp.write_text("\n".join(reqs) + "\n")
    return str(python)


def main(argv: list[str] | None = None) -> int:
    """Compile and pack the kernels for each ``--python`` (or check the archives); exit code.

    Parameters
    ----------
    argv : list of str, optional
        ``--python PATH_OR_VERSION`` (repeatable), ``--venv-dir``, ``--check`` (default:
        ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 when ``--check`` finds a stale archive.
    """
    ap = argparse.ArgumentParser(prog="python -m orchestration.tools.ship_kernels",
                                 description="compile the model kernels into the library's archives")
    ap.add_argument("--python", action="append", default=None,
                    help="an interpreter (a path) or a version (3.12: an environment with the pinned"
                         f" packages is made for it); repeatable; default: {', '.join(SUPPORTED_PYTHONS)}")
    ap.add_argument("--venv-dir", default=str(Path.home() / ".cache" / "hsv-cosim" / "ship-kernels"),
                    help="where the environments of --python VERSION are made (default: %(default)s)")
    ap.add_argument("--check", action="store_true", help="only say whether the archives are current")
    args = ap.parse_args(argv)
    folders = current_kernel_folders()
    if args.check:
        lines = check(folders)
        print("\n".join(lines))
        return 1 if any(line.startswith("STALE") for line in lines) else 0
    here = f"{sys.version_info[0]}.{sys.version_info[1]}"
    for spec in args.python or list(SUPPORTED_PYTHONS):
        if os.sep in spec:
            python = spec
        elif spec == here:
            python = sys.executable
        else:
            python = build_environment(spec, Path(args.venv_dir))
        with tempfile.TemporaryDirectory(prefix="hsv-ship-kernels-") as tmp:
            res = warm_portable_kernels(tmp, python=python, use_library_cache=False)
            got = sorted(res["folders"].values())
            if got != folders:
                raise SystemExit(f"{python} compiled {got}, the sources here need {folders}:"
                                 " it imports another copy of the library")
            major, minor = res["python"]
            archive = Path(jit.library_kernel_archive((major, minor)))
            size = pack(Path(res["cache"]), got, archive)
            print(json.dumps({"python": f"{major}.{minor}", "archive": str(archive), "bytes": size,
                              "compiled": res["compiled"], "compile_s": round(res["compile_s"], 1)}),
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
