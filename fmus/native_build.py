"""Compile the FMUs' FMI library, ``fmus/native/hsv_fmi2.c``, and put it into a built FMU.

PythonFMU 0.7.0 ships its C++ export library prebuilt, and that library corrupts the Python
heap (``docs/fmus.md``, "The FMI library"): it releases a borrowed reference to the slave
module's ``__dict__`` at every ``fmi2Instantiate``, which ends in the intermittent
``corrupted double-linked list`` abort at interpreter exit.  Its C++ sources are in neither
the sdist nor the wheel, so the FMU build compiles its own library, ``hsv_fmi2.c``, which
drives the same Python side of PythonFMU (the slave's ``do_step``, ``get_real``, ...) and
replaces ``binaries/linux64/<model identifier>.so`` in every FMU.  The Windows binary that
PythonFMU adds (``binaries/win64``, the same defective library) is removed: the FMUs declare
the one platform they were built and tested on.

The library is compiled once per source, compiler and Python version into ``<dest>/.native``
(``cc`` or ``$CC``; the Python headers of the running interpreter), with ``-Wall -Wextra``
(``tests/fmus/test_native.py`` compiles it with ``-Werror`` too).
"""
from __future__ import annotations

import hashlib
import io
import os
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "hsv_fmi2.c"
#: compiler flags (position-independent shared library, only the fmi2 functions exported)
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-std=gnu11")
#: the file in the FMU's resources that fmi2Instantiate checks fmuGUID against
GUID_FILE = "fmu_guid.txt"
PLATFORM = "linux64"


class NativeBuildError(RuntimeError):
    """The FMI library could not be compiled (the message says what is missing)."""


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise NativeBuildError(
            f"building the FMUs compiles {SOURCE.name} (their FMI library) and needs a C compiler:"
            " none found (set CC, or install one: apt-get install gcc)")
    return cc


def _python_include() -> Path:
    inc = Path(sysconfig.get_paths()["include"])
    if not (inc / "Python.h").is_file():
        raise NativeBuildError(
            f"building the FMUs compiles {SOURCE.name} against the Python headers, and {inc}"
            f" has no Python.h (install the headers of Python {sys.version.split()[0]}, e.g."
            f" apt-get install python3-dev)")
    return inc


def library_hash() -> str:
    """SHA-256 over the library's source, flags and the Python version it is compiled for."""
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(CFLAGS).encode())
    h.update(f"{sys.implementation.cache_tag} {sys.version}".encode())
    return h.hexdigest()


def build_library(cache_dir: str | Path) -> Path:
    """The compiled library in ``cache_dir`` (compiled now unless already there)."""
    if sys.platform != "linux":
        raise NativeBuildError(f"the FMUs are built for {PLATFORM}; this is {sys.platform}")
    cache_dir = Path(cache_dir)
    out = cache_dir / f"hsv_fmi2-{library_hash()[:16]}.so"
    if out.is_file():
        return out
    cache_dir.mkdir(parents=True, exist_ok=True)
    cc = _compiler()
    tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
    cmd = [cc, *CFLAGS, f"-I{_python_include()}", "-o", str(tmp), str(SOURCE), "-lpthread"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise NativeBuildError(f"compiling {SOURCE} failed (exit {proc.returncode}):\n"
                               f"  {' '.join(cmd)}\n{proc.stderr.strip()}")
    tmp.replace(out)
    return out


def install_library(fmu_path: str | Path, library: str | Path) -> None:
    """Rewrite the FMU zip: ``binaries/linux64/<id>.so`` = ``library``, no ``binaries/win64``,
    and ``resources/fmu_guid.txt`` = the modelDescription's guid."""
    fmu_path = Path(fmu_path)
    with zipfile.ZipFile(fmu_path) as zin:
        members = [(info, zin.read(info)) for info in zin.infolist()]
    md = dict((i.filename, d) for i, d in members)["modelDescription.xml"]
    root = ET.fromstring(md)
    guid = root.get("guid")
    ident = root.find("CoSimulation").get("modelIdentifier")
    binary = f"binaries/{PLATFORM}/{ident}.so"
    names = {i.filename for i, _ in members}
    if binary not in names:
        raise NativeBuildError(f"{fmu_path.name}: PythonFMU wrote no {binary}")
    so = Path(library).read_bytes()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for info, data in members:
            if info.filename.startswith("binaries/") and not info.filename.startswith(
                    f"binaries/{PLATFORM}/"):
                continue  # PythonFMU's win64 library (the defective one)
            if info.filename == f"resources/{GUID_FILE}":
                continue
            if info.filename == binary:
                data = so
            out = zipfile.ZipInfo(info.filename, date_time=info.date_time)
            out.external_attr = info.external_attr
            out.compress_type = zipfile.ZIP_DEFLATED
            zout.writestr(out, data)
        guid_info = zipfile.ZipInfo(f"resources/{GUID_FILE}", date_time=members[0][0].date_time)
        guid_info.external_attr = 0o644 << 16
        guid_info.compress_type = zipfile.ZIP_DEFLATED
        zout.writestr(guid_info, f"{guid}\n")
    tmp = fmu_path.with_suffix(fmu_path.suffix + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(fmu_path)
