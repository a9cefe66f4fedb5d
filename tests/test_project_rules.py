"""Project rules checked on the source: layering, constants in one place, no asserts that cannot fail."""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIB = ROOT / "hsv_components"


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_physics_library_has_no_fmi_or_orchestration_imports():
    bad = {p.name: sorted(_imports(p) & {"pythonfmu", "fmpy", "orchestration"})
           for p in LIB.rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_gas_dynamics_and_atmosphere_sit_below_the_vehicle_model():
    """atmosphere and gasdynamics must not import the vehicle-level modules (one-way pipeline)."""
    upper = {"truth_model", "trim", "linearize", "calibration", "cdm", "cdm_fit", "aerodynamics",
             "propulsion", "structure", "params"}
    for name in ("atmosphere.py", "gasdynamics.py", "constants.py", "units.py", "errors.py"):
        tree = ast.parse((LIB / name).read_text())
        rel = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 1}
        assert not (rel & upper), f"{name} imports {sorted(rel & upper)}"


def test_physical_constants_are_not_spelled_outside_constants():
    pattern = re.compile(r"(?<![\d.])(9\.80665|287\.05\d*|8314\.32|6371000|1\.458e-6)(?![\d])")
    offenders = []
    for p in LIB.rglob("*.py"):
        if p.name in ("constants.py", "units.py"):
            continue
        for i, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if pattern.search(code):
                offenders.append(f"{p.name}:{i}: {line.strip()}")
    assert offenders == []


def test_no_assert_on_a_constant_or_a_display():
    """An assert whose test is a constant, a tuple or a list can never fail (STYLE G11)."""
    offenders = []
    for p in (ROOT / "tests").rglob("*.py"):
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Assert) and isinstance(node.test, (ast.Constant, ast.Tuple, ast.List)):
                offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


# ---------------------------------------------------------------------------------------
# orchestration: the layout rules (issue 14)
ORCH = ROOT / "orchestration"


def _orch_modules() -> dict[str, Path]:
    """``orchestration.x`` -> its file, for every module of the package."""
    return {"orchestration" + ("" if p.stem == "__init__" else f".{p.stem}"): p for p in sorted(ORCH.glob("*.py"))}


def _resolve(module: str, node: ast.ImportFrom) -> str:
    """The absolute name of an ``ImportFrom``'s module, seen from ``module``."""
    if node.level == 0:
        return node.module or ""
    base = module.rsplit(".", node.level)[0] if not module.endswith("__init__") else module
    return f"{base}.{node.module}" if node.module else base


def _orch_import_edges() -> dict[str, set[str]]:
    """module -> the orchestration modules it imports (at any level: a cycle held together by an
    import inside a function is still a cycle)."""
    mods = _orch_modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = _resolve(mod, node)
                targets = [src] + [f"{src}.{a.name}" for a in node.names]
            edges[mod].update(t for t in targets if t in mods and t != mod and t != "orchestration")
    return edges


def test_orchestration_has_no_import_cycles():
    """No two orchestration modules import each other, directly or through others (Tarjan's
    strongly connected components of the import graph)."""
    edges = _orch_import_edges()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    assert cycles == [], f"import cycles: {cycles}"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_orchestration_uses_no_private_name_of_another_module():
    """No ``from .run import _fmu_paths`` and no ``run._fmu_paths``: what another module needs
    is public (in orchestration, its tests and the benchmarks)."""
    mods = _orch_modules()
    offenders = []
    files = [(m, p) for m, p in mods.items()]
    files += [(None, p) for p in sorted((ROOT / "tests" / "orchestration").rglob("*.py"))]
    files += [(None, p) for p in sorted((ROOT / "benchmarks").glob("*.py"))]
    for mod, path in files:
        tree = ast.parse(path.read_text())
        aliases = set()  # local names bound to an orchestration module
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                src = _resolve(mod or "tests.x", node) if node.level else (node.module or "")
                if src not in mods:
                    continue
                for a in node.names:
                    if f"{src}.{a.name}" in mods:
                        aliases.add(a.asname or a.name)
                    elif _private(a.name) and src != mod:
                        offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: from {src} import {a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods and a.asname:
                        aliases.add(a.asname)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and _private(node.attr)):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value.id}.{node.attr}")
    assert offenders == [], "\n".join(offenders)


def _function_level_imports(path: Path) -> list[ast.stmt]:
    out = []

    def walk(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                out.append(child)
            walk(child, inside)

    walk(ast.parse(path.read_text()), False)
    return out


def test_orchestration_imports_inside_functions_only_with_a_measured_reason():
    """An import inside a function is there only where laziness is measured to matter, and says
    why in a ``# lazy: <reason>`` comment on its line or in the comment above it (one comment may
    head a group of imports, or a ``try:`` around them); the rest sit at the top of the module,
    where the reader of its imports sees its dependencies."""
    offenders = []
    for path in sorted(ORCH.glob("*.py")):
        lines = path.read_text().splitlines()
        for node in _function_level_imports(path):
            i = node.lineno - 1
            ok = "# lazy:" in lines[i]
            while not ok and i > 0:
                i -= 1
                text = lines[i].strip()
                if "# lazy:" in text and text.startswith("#"):
                    ok = True
                elif not (text.startswith(("#", "from ", "import ", "try:")) or text == ""):
                    break
            if not ok:
                offenders.append(f"{path.name}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    assert offenders == [], "\n".join(offenders)
