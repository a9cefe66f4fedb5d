"""Optional compilation of the model hot paths with numba: one source, two bindings.

The truth-model derivative is scalar Python (``math`` on floats).  Plain CPython runs it in
about 35 us; the issue's budget is 20 us.  numba (a pinned dependency, a wheel on PyPI, no
compiler needed) compiles the *same* functions to machine code.  Nothing is written twice:

* every hot function is written in the subset numba compiles (floats, tuples, ``math``);
* where the Python version raises a rich error (:mod:`hsv_components.errors`), the compiled
  version is built with that name bound to a *kernel variant* that returns NaN instead
  (``KERNEL_VARIANTS`` of :mod:`~hsv_components.physics.gasdynamics` and
  :mod:`~hsv_components.physics.atmosphere`), and the model's own explicit domain checks call an
  error hook that, compiled, raises a plain ``ValueError``;
* the caller (:class:`~hsv_components.physics.truth_model.TruthModel`) catches that and re-runs the
  evaluation in plain Python, where the error is raised with the quantity, its value and
  the allowed range.  The error path is slow; the normal path is compiled.

:func:`compile_kernel` rebinds the globals of a set of functions so that they call each
other's compiled versions, then compiles them with ``numba.njit`` on first call.

**Kernel cache** (compiling all the kernels takes 20-30 s on an empty cache; loading them
from the cache about 0.2 s).  numba's own cache is keyed by the *path* of each
source file, so a copy of the library in a fresh folder (an FMU unzipped by an importer)
misses it.  The kernels here use a cache of their own (:class:`_KernelCache`, built on numba's
``FunctionCache``) keyed by *content*: one folder per kernel, ``<tag>-<digest>``, the digest
being the SHA-256 of the module names and contents of all the kernel's source files, the same
for the installed package and for any copy of it.  Where the cache lives
(:func:`cache_status`):

1. ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/hsv-cosim/numba`` (default
   ``~/.cache/hsv-cosim/numba``), if it can be written;
2. else (an unwritable or missing home) a private folder in the temporary directory,
   ``<tmp>/hsv-cosim-numba-<uid>`` (created mode 0700, refused unless this user owns it and
   nobody else can write it), with a one-line warning: later processes find it too;
3. else nothing is saved (a warning says so) and only the read-only caches below are used.

Read-only caches are searched after it, in order: ``$HSV_COSIM_KERNEL_CACHE_PATH``
(``os.pathsep``-separated folders), the folders given to :func:`add_kernel_cache_dir` (an
FMU adds the cache shipped in its ``resources/kernel_cache``, ``fmus/build.py``) and last the
library's own archive (:func:`library_kernel_cache`).  An entry found there is copied into the
writable cache.  numba checks each entry against the numba version, the Python version and the
CPU; a read-only cache may hold entries for this machine's CPU or *portable* ones, compiled for
the x86-64 baseline (numba's ``NUMBA_CPU_NAME=generic``, no CPU features: measured as fast as
this machine's code on the truth model, and giving the same bits), which any x86-64 CPU loads.

**The library's archive.**  ``hsv_components/data/kernel_cache/cp<major><minor>.tar.xz``, one
per supported Python (about 0.8 MB each), holds every kernel compiled for that baseline
(``python -m orchestration.tools.ship_kernels``; a test fails when a kernel source changes
until they are compiled again).  The first process on a machine unpacks the one for its Python
into ``<writable cache>/library-<digest>`` (0.15 s), so that a fresh install compiles nothing:
not in its first run, nor when it builds its FMUs (which ship those portable entries).
``HSV_COSIM_LIBRARY_KERNELS=0`` leaves it out (the kernels are then compiled, about 30 s).

:func:`compile_stats` counts the kernel compilations (cache misses) of the process and their
time, for the progress output; :func:`on_compile` registers a callback called when one starts.
:func:`hsv_components.analysis.kernels.warm_kernels` compiles (or loads) every kernel ahead of time.

Without numba, or with ``HSV_COSIM_JIT=0`` in the environment, :data:`JIT_ENABLED` is False and
the models run the plain Python functions (same results, slower).
"""
from __future__ import annotations

import hashlib
import os
import stat
import sys
import tempfile
import threading
import time
import types
from dataclasses import dataclass
from typing import Callable, Iterable

# in a module of their own: the truth-model kernel compiles the hook, so its cache key covers
# the hook's file, and an edit of this cache machinery must not make every cache stale
from .kernel_errors import KernelDomainError, error_hook_kernel  # noqa: F401 - re-exported

numba = None
if os.environ.get("HSV_COSIM_JIT", "1").strip().lower() not in ("0", "false", "no", "off"):
    try:
        import numba  # noqa: F811
    except ImportError:  # the models still run, in plain Python
        numba = None

#: True when the hot paths are compiled with numba.
JIT_ENABLED: bool = numba is not None


#: a function may carry extra ``numba.njit`` options for :func:`compile_kernel` in this
#: attribute (e.g. ``{"inline": "always"}``: inlined into its compiled callers at numba's IR level)
KERNEL_OPTIONS_ATTRIBUTE = "kernel_njit_options"


# ---------------------------------------------------------------------------- kernel cache
#: read-only kernel caches, searched after the writable one (see the module docstring)
CACHE_PATH_ENV = "HSV_COSIM_KERNEL_CACHE_PATH"
_EXTRA_DIRS: list[str] = []
_LOCK = threading.Lock()


@dataclass(frozen=True)
class CacheStatus:
    """Where the kernel cache is: ``directory`` (None: nothing can be written), the folder that
    was wanted (``wanted``), and ``message``: empty, or the one-line warning of a fallback."""

    directory: str | None
    wanted: str
    message: str


_STATUS: CacheStatus | None = None


def wanted_cache_dir() -> str:
    """``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/hsv-cosim/numba`` (``~/.cache/...``)."""
    explicit = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if explicit:
        return os.path.abspath(explicit)
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.abspath(os.path.join(base, "hsv-cosim", "numba"))


def _writable_dir(path: str) -> str | None:
    """None if ``path`` exists (made now) and a file can be created in it, else the reason."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _private_temp_dir() -> tuple[str | None, str]:
    """``<tmp>/hsv-cosim-numba-<uid>``, mode 0700 and owned by this user; (path or None, reason).
    The cache holds pickled machine code, so a folder someone else could write is refused."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    path = os.path.join(tempfile.gettempdir(), f"hsv-cosim-numba-{uid}")
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        return None, f"{path}: {exc.strerror or exc}"
    try:
        st = os.lstat(path)
    except OSError as exc:
        return None, f"{path}: {exc.strerror or exc}"
    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != uid) \
            or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return None, f"{path} is not a folder owned by this user and closed to others"
    why = _writable_dir(path)
    return (path, "") if why is None else (None, f"{path}: {why}")


def cache_status() -> CacheStatus:
    """The kernel cache of this process (resolved once, on first use; see the module docstring)."""
    global _STATUS
    with _LOCK:
        if _STATUS is not None:
            return _STATUS
        wanted = wanted_cache_dir()
        why = _writable_dir(wanted)
        if why is None:
            _STATUS = CacheStatus(wanted, wanted, "")
        else:
            temp, why_temp = _private_temp_dir()
            if temp is not None:
                msg = (f"hsv-cosim: the kernel cache {wanted} cannot be written ({why}); using {temp}"
                       " instead (set NUMBA_CACHE_DIR to a writable folder to choose)")
            else:
                msg = (f"hsv-cosim: no writable kernel cache ({wanted}: {why}; {why_temp}): the model"
                       " kernels are compiled in every process unless an FMU ships them (set"
                       " NUMBA_CACHE_DIR to a writable folder)")
            _STATUS = CacheStatus(temp, wanted, msg)
            _warn(msg)  # one line, once per process (an FMU also logs it through FMI logging)
        return _STATUS


def add_kernel_cache_dir(path) -> bool:
    """Search the folder ``path`` (read-only, e.g. an FMU's ``resources/kernel_cache``) for
    compiled kernels after the writable cache; False if it is not a folder.

    Parameters
    ----------
    path : str or path-like
        The folder.

    Returns
    -------
    bool
        True if it is a folder (it is then searched).
    """
    path = os.path.abspath(os.fspath(path))
    if not os.path.isdir(path):
        return False
    with _LOCK:
        if path not in _EXTRA_DIRS:
            _EXTRA_DIRS.append(path)
    return True


def kernel_cache_dirs() -> list[str]:
    """The read-only caches searched, in order: ``$HSV_COSIM_KERNEL_CACHE_PATH``, then
    :func:`add_kernel_cache_dir`'s, then the library's own (:func:`library_kernel_cache`)."""
    env = [os.path.abspath(p) for p in os.environ.get(CACHE_PATH_ENV, "").split(os.pathsep) if p.strip()]
    with _LOCK:
        dirs = env + [p for p in _EXTRA_DIRS if p not in env]
    shipped = library_kernel_cache()
    return dirs + ([shipped] if shipped is not None and shipped not in dirs else [])


# ------------------------------------------------------------ the library's portable kernels
#: the folder of the kernel archives shipped with the library, one per Python version
LIBRARY_CACHE_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "kernel_cache")
#: ``0`` (or false/no/off) in the environment: the library's archive is not used (a fresh compile)
LIBRARY_CACHE_ENV = "HSV_COSIM_LIBRARY_KERNELS"
#: the CPU name of the portable entries (numba's ``NUMBA_CPU_NAME=generic``: the x86-64 baseline,
#: no CPU features), whatever the CPU that loads them
PORTABLE_CPU_NAME = "generic"
_UNPACKED: dict[tuple, str] = {}  # (archive, size, mtime, cache root) -> its unpacked folder


def library_kernel_archive(python: tuple[int, int] | None = None) -> str:
    """The path of the library's kernel archive for a Python version (default: this one),
    ``<package>/data/kernel_cache/cp<major><minor>.tar.xz`` (it may not exist).

    Parameters
    ----------
    python : (int, int), optional
        Major and minor version (default: the running interpreter's).

    Returns
    -------
    str
        The path.
    """
    major, minor = python if python is not None else sys.version_info[:2]
    return os.path.join(LIBRARY_CACHE_DIR, f"cp{major}{minor}.tar.xz")


def library_cache_enabled() -> bool:
    """False if :data:`LIBRARY_CACHE_ENV` is ``0``/false/no/off (the library's archive is then
    not used)."""
    return os.environ.get(LIBRARY_CACHE_ENV, "1").strip().lower() not in ("0", "false", "no", "off")


def library_kernel_cache() -> str | None:
    """The library's portable kernels, unpacked: the archive :func:`library_kernel_archive`
    (compiled for the x86-64 baseline, :data:`PORTABLE_CPU_NAME`, by
    ``python -m orchestration.tools.ship_kernels``) extracted once into
    ``<writable cache>/library-<archive digest>``.  None without numba, without an archive for
    this Python, without a writable cache, with :data:`LIBRARY_CACHE_ENV` off, or if the archive
    cannot be read (a one-line warning says so; the kernels are then compiled)."""
    archive = library_kernel_archive()
    return unpack_kernel_archive(archive) if library_cache_enabled() and os.path.isfile(archive) else None


def unpack_kernel_archive(archive) -> str | None:
    """A kernel archive (the library's format, :func:`library_kernel_archive`) unpacked once
    into ``<writable cache>/library-<its digest>``; the folder, or None without numba, without
    a writable cache or if it cannot be read (one warning line; a miss, never an error).

    Parameters
    ----------
    archive : str or path-like
        The ``.tar.xz``.

    Returns
    -------
    str or None
        The unpacked folder (a read-only cache, see :func:`add_kernel_cache_dir`).
    """
    archive = os.path.abspath(os.fspath(archive))
    root = cache_status().directory if numba is not None else None
    if root is None:
        return None
    try:
        st = os.stat(archive)
        key = (archive, st.st_size, st.st_mtime_ns, root)
    except OSError as exc:
        _warn(f"hsv-cosim: the compiled kernels {archive} cannot be read ({exc.strerror});"
              " the kernels are compiled instead")
        return None
    if key in _UNPACKED:  # once per process (every FMU instance asks), a failure included
        folder = _UNPACKED[key]
        if folder is None or os.path.isdir(folder):
            return folder
    try:
        folder = _unpack_archive(archive, root)
    except Exception as exc:  # noqa: BLE001 - a damaged archive costs a compile, never an error
        _warn(f"hsv-cosim: the compiled kernels {archive} cannot be read"
              f" ({type(exc).__name__}: {exc}); the kernels are compiled instead")
        folder = None
    _UNPACKED[key] = folder
    return folder


def _warn(msg: str) -> None:
    """One line on stderr (a missing or closed stderr is no error)."""
    try:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _unpack_archive(archive: str, root: str) -> str:
    """Extract ``archive`` into ``root/library-<its SHA-256, 12 hex>`` unless there already; the
    folder (complete or absent: extracted beside it, then renamed)."""
    import tarfile  # lazy: only the first process on a machine unpacks

    with open(archive, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()[:12]
    folder = os.path.join(root, f"library-{digest}")
    if os.path.isdir(folder):
        return folder
    tmp = tempfile.mkdtemp(prefix=f"library-{digest}.", dir=root)
    try:
        with tarfile.open(archive, "r:xz") as tar:
            members = tar.getmembers()
            for m in members:  # only plain files and folders, inside the target
                parts = m.name.split("/")
                if not (m.isfile() or m.isdir()) or m.name.startswith("/") or ".." in parts:
                    raise ValueError(f"member {m.name!r} is not a plain file below the archive's root")
            tar.extractall(tmp, members=members, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
        try:
            os.rename(tmp, folder)
        except OSError:  # another process was first
            if not os.path.isdir(folder):
                raise
    finally:
        if os.path.isdir(tmp):
            import shutil  # lazy: as above
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


#: tag -> the cache folder name of each kernel compiled in this process ("truth_model-<digest>")
KERNEL_FOLDERS: dict[str, str] = {}


@dataclass(frozen=True)
class CompileStats:
    """Kernel compilations (cache misses) in this process: how many top-level compilations
    (a caller's compilation includes its callees') and the seconds they took."""

    count: int
    seconds: float


_compile_count = 0
_compile_seconds = 0.0
_compile_depth = 0
_compile_t0 = 0.0
_compile_callbacks: list[Callable[[], None]] = []


def compile_stats() -> CompileStats:
    """The kernel compilations of this process so far, and of child processes on its behalf
    (:func:`record_child_compile`; see :class:`CompileStats`)."""
    return CompileStats(_compile_count, _compile_seconds)


def record_child_compile(count: int, seconds: float) -> None:
    """Count compilations that a child process made for this one
    (:func:`hsv_components.analysis.kernels.warm_portable_kernels`) in :func:`compile_stats`.

    Parameters
    ----------
    count : int
        Top-level compilations of the child.
    seconds : float
        Their time [s].
    """
    global _compile_count, _compile_seconds
    if count > 0:
        _compile_count += int(count)
        _compile_seconds += float(seconds)


def announce_compile() -> None:
    """Call the :func:`on_compile` callbacks: a compilation starts (in a child process for this
    one: its own compile events are not seen here)."""
    for cb in list(_compile_callbacks):
        try:
            cb()
        except Exception:  # noqa: BLE001 - a progress callback must not stop a compile
            pass


def on_compile(callback: Callable[[], None]) -> Callable[[], None]:
    """Call ``callback()`` whenever a kernel compilation starts (a cache miss); returns a
    function that unregisters it.

    Parameters
    ----------
    callback : callable
        Called without arguments.

    Returns
    -------
    callable
        ``remove()``, which unregisters the callback.
    """
    _compile_callbacks.append(callback)

    def remove() -> None:
        if callback in _compile_callbacks:
            _compile_callbacks.remove(callback)
    return remove


if numba is not None:
    from numba.core import event as _event
    from numba.core.caching import (FunctionCache, CompileResultCacheImpl, IndexDataCacheFile,
                                    _CacheLocator)

    class _CompileListener(_event.Listener):
        """Counts the compilations of the kernels' dispatchers (numba's "numba:compile" event)."""

        @staticmethod
        def _ours(event) -> bool:
            data = event.data or {}
            disp = data.get("dispatcher")
            return getattr(getattr(disp, "py_func", None), "_hsv_kernel_key", None) is not None

        def on_start(self, event):
            global _compile_depth, _compile_t0
            if not self._ours(event):
                return
            if _compile_depth == 0:
                _compile_t0 = time.perf_counter()
                announce_compile()
            _compile_depth += 1

        def on_end(self, event):
            global _compile_depth, _compile_count, _compile_seconds
            if not self._ours(event):
                return
            _compile_depth -= 1
            if _compile_depth == 0:
                _compile_count += 1
                _compile_seconds += time.perf_counter() - _compile_t0

    _event.register("numba:compile", _CompileListener())

    class _KernelLocator(_CacheLocator):
        """The cache folder of one kernel function: ``<cache>/<tag>-<digest>``, stamped with the
        digest of the kernel's sources (not with the file's path or time)."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._folder, self._stamp = py_func._hsv_kernel_key
            root = cache_status().directory
            self._root = root
            self._cache_path = os.path.join(root if root is not None else tempfile.gettempdir(),
                                            self._folder)

        def ensure_cache_path(self):
            if self._root is None:
                raise OSError("no writable kernel cache")
            super().ensure_cache_path()

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return self._stamp

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                pass  # saving fails quietly (cache_status said why); loading still works
            return self

    class _KernelCacheImpl(CompileResultCacheImpl):
        _locator_classes = [_KernelLocator]

    class _KernelCache(FunctionCache):
        """numba's per-function cache, in the kernel's content-keyed folder, then in the
        read-only folders (:func:`kernel_cache_dirs`); a hit there is copied into the writable
        one.  A cache that cannot be written costs a compile, never an error."""

        _impl_class = _KernelCacheImpl

        def _load_overload(self, sig, target_context):
            data = super()._load_overload(sig, target_context)
            if data is not None or not self._enabled:
                return data
            key = self._index_key(sig, target_context.codegen())
            # a read-only cache may hold this CPU's entries (an FMU built here) or portable ones
            # (compiled for the x86-64 baseline: the library's archive, FMUs built anywhere)
            portable = (key[0], (key[1][0], PORTABLE_CPU_NAME, ""), key[2])
            folder, stamp = self._py_func._hsv_kernel_key
            for root in kernel_cache_dirs():
                shipped = IndexDataCacheFile(os.path.join(root, folder), self._impl.filename_base, stamp)
                raw = None
                for k in (key, portable) if portable != key else (key,):
                    try:
                        raw = shipped.load(k)
                    except Exception:  # noqa: BLE001 - an unreadable or foreign file is a miss
                        raw = None
                    if raw is not None:
                        break
                if raw is None:
                    continue
                if self._impl.locator._root is not None:
                    try:
                        self._cache_file.save(key, raw)
                    except OSError:
                        pass
                return self._impl.rebuild(target_context, raw)
            return None

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            except OSError:
                pass  # no writable cache: cache_status() has warned once


def rebind(func: Callable, **bindings: Callable) -> Callable:
    """A plain-Python copy of ``func`` whose global names in ``bindings`` mean something else.

    Parameters
    ----------
    func : callable
        A plain Python function.
    **bindings : callable
        Global name -> the object it means in the copy.

    Returns
    -------
    callable
        The copy (same code, defaults, closure, name and docstring).
    """
    ns = dict(func.__globals__)
    ns.update(bindings)
    f = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__, func.__closure__)
    f.__qualname__ = func.__qualname__
    f.__doc__ = func.__doc__
    return f


def compile_kernel(functions: Iterable[Callable], bindings: dict[str, Callable],
                   tag: str = "kernel") -> dict[str, Callable]:
    """Compile ``functions`` (and ``bindings``) so that they call each other compiled.

    Parameters
    ----------
    functions : iterable of functions
        The functions to compile, each under its own ``__name__``; a function's
        :data:`KERNEL_OPTIONS_ATTRIBUTE` attribute, if it has one, adds ``numba.njit`` options.
    bindings : dict
        Global name -> function to use *instead* of what the name means in the defining
        module (a kernel variant or an error hook); compiled too.
    tag : str
        Appended to the compiled functions' qualified names, so that two kernels that bind
        the same function differently (the RK4 of the truth model and of the CDM) keep
        separate cache entries, and the name of the kernel's cache folder
        (``<tag>-<digest>``, :data:`KERNEL_FOLDERS`).  A digest of the source files of every
        function of the kernel is appended too: a compiled caller inlines its callees, so
        without the digest an edit of the truth model would leave the cached ``rk4_advance``
        running the old model.  The cache is keyed by that digest (content), not by the files'
        paths (see the module docstring).

    Returns
    -------
    dict
        ``__name__`` (and binding name) -> compiled dispatcher; empty without numba.
    """
    if numba is None:
        return {}
    table: dict[str, Callable] = {}
    pending: list[tuple[str, Callable]] = [(f.__name__, f) for f in functions]
    pending += list(bindings.items())
    digest = _sources_digest((func for _, func in pending), full=True)
    folder = f"{tag}-{digest[:12]}"
    KERNEL_FOLDERS[tag] = folder
    tag = f"{tag}_{digest[:12]}"
    namespaces: dict[int, dict] = {}
    for name, func in pending:
        mod_globals = func.__globals__
        ns = namespaces.get(id(mod_globals))
        if ns is None:
            ns = dict(mod_globals)
            namespaces[id(mod_globals)] = ns
        rebound = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__,
                                     func.__closure__)
        rebound.__qualname__ = f"{func.__qualname__}__{tag}"
        rebound._hsv_kernel_key = (folder, digest)
        compiled = numba.njit(**getattr(func, KERNEL_OPTIONS_ATTRIBUTE, {}))(rebound)
        compiled._cache = _KernelCache(rebound)  # what njit(cache=True) does, with our cache
        table[name] = compiled
        table.setdefault(func.__name__, compiled)  # its own name, for its callers
    for ns in namespaces.values():  # every namespace sees every compiled function
        ns.update(table)
    return table


def _sources_digest(functions: Iterable[Callable], full: bool = False) -> str:
    """SHA-256 of the source files that define ``functions`` (the kernel's cache key), short
    (12 hex digits) unless ``full``: of each file's module name and content, not its path, so
    that a copy of the library elsewhere (an unzipped FMU) has the same key."""
    functions = list(functions)
    digest = hashlib.sha256()
    modules = {f.__code__.co_filename: str(f.__globals__.get("__name__", "")) for f in functions}
    for path in sorted(modules, key=lambda p: (modules[p], os.path.basename(p))):
        digest.update(modules[path].encode() + b"\0" + os.path.basename(path).encode() + b"\0")
        try:
            with open(path, "rb") as fh:
                digest.update(fh.read())
        except OSError:  # no source file (frozen or zipped): the byte code stands in for it
            for f in functions:
                if f.__code__.co_filename == path:
                    digest.update(f.__code__.co_code)
    return digest.hexdigest() if full else digest.hexdigest()[:12]
