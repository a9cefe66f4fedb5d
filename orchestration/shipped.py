"""The scenarios shipped with hsv-cosim: find them by name, list them, copy them out.

In an installed hsv-cosim they are the package data ``orchestration.shipped_scenarios``; in a
source checkout (an editable install) they are the checkout's ``scenarios/`` folder, which the
wheel packages under that name.  ``hsv-cosim run thesis_mach_tracking`` runs the shipped
``thesis_mach_tracking.toml``; ``hsv-cosim scenarios`` lists them and ``--copy DIR`` copies
them out to edit.
"""
from __future__ import annotations

import importlib.util
import shutil
import tomllib
from pathlib import Path

SUFFIX = ".toml"


def shipped_dir() -> Path:
    """The folder of the shipped scenario files."""
    # a data-only (namespace) package: its folder is its search location
    spec = importlib.util.find_spec("orchestration.shipped_scenarios")
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        if Path(location).is_dir():
            return Path(location)
    return Path(__file__).resolve().parents[1] / "scenarios"  # a source checkout


def shipped_scenarios() -> dict[str, Path]:
    """Name (the file name without ``.toml``) -> path of every shipped scenario, sorted."""
    return {p.stem: p for p in sorted(shipped_dir().glob(f"*{SUFFIX}"))}


def describe(path: Path) -> str:
    """The scenario's ``description`` (or its first comment line), for the listing.

    Parameters
    ----------
    path : pathlib.Path
        The scenario file.

    Returns
    -------
    str
        The description, or ``""``.
    """
    try:
        data = tomllib.loads(path.read_text())
        text = data.get("scenario", {}).get("description") or data.get("campaign", {}).get("description")
        if text:
            return str(text)
    except (OSError, ValueError):
        pass
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def resolve_scenario(arg: str | Path) -> Path:
    """``arg`` as a path if it names a file, else the shipped scenario of that name (with or
    without ``.toml``); a path that does not exist and is no shipped name is returned as it
    is, for the loader to report.

    Parameters
    ----------
    arg : str or pathlib.Path
        A path or a shipped scenario's name.

    Returns
    -------
    pathlib.Path
        The path.
    """
    path = Path(arg)
    if path.exists():
        return path
    if path.parent == Path(".") and path.name:
        name = path.name[:-len(SUFFIX)] if path.name.endswith(SUFFIX) else path.name
        shipped = shipped_scenarios().get(name)
        if shipped is not None:
            return shipped
    return path


def unknown_scenario_problem() -> str:
    """What is wrong with a scenario argument that is neither a file nor a shipped name."""
    names = ", ".join(shipped_scenarios())
    return (f"no such file, and no shipped scenario of that name (shipped: {names};"
            " `hsv-cosim scenarios` lists them)")


def unknown_scenario_hint(arg: str | Path) -> str:
    """The sentence for a scenario argument that is neither a file nor a shipped name.

    Parameters
    ----------
    arg : str or pathlib.Path
        The argument as given.

    Returns
    -------
    str
        The sentence, listing the shipped scenarios.
    """
    return f"{arg}: {unknown_scenario_problem()}"


def copy_scenarios(dest: str | Path, force: bool = False) -> list[Path]:
    """Copy every shipped scenario into ``dest``; an existing file is kept unless ``force``.

    Parameters
    ----------
    dest : str or pathlib.Path
        The folder (created if needed).
    force : bool, optional
        Overwrite existing files.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    FileExistsError
        If a file would be overwritten without ``force`` (nothing is copied then).
    """
    dest = Path(dest)
    sources = shipped_scenarios()
    clash = [dest / p.name for p in sources.values() if (dest / p.name).exists()]
    if clash and not force:
        raise FileExistsError(f"{dest}: {len(clash)} of the files exist ({clash[0].name}, ...);"
                              " pass --force to overwrite them")
    dest.mkdir(parents=True, exist_ok=True)
    out = []
    for p in sources.values():
        shutil.copyfile(p, dest / p.name)
        out.append(dest / p.name)
    return out
