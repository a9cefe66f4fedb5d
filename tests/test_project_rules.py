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


#: the layers of hsv_components, lowest first: a module may import from its own layer and the
#: ones below it, never from a higher one.  "base" is the package's top-level modules.
LAYERS = ("base", "physics", "operating_points", "design_model", "control", "analysis")
#: base modules that must stay below the vehicle model inside the physics layer
PHYSICS_FOUNDATIONS = ("atmosphere", "gasdynamics")


def _layer_of(module: str) -> str:
    """The layer of a hsv_components-relative dotted module name ("" is the package)."""
    head = module.split(".")[0] if module else ""
    return head if head in LAYERS else "base"


def _module_name(path: Path) -> str:
    rel = path.relative_to(LIB).with_suffix("")
    parts = [q for q in rel.parts if q != "__init__"]
    return ".".join(parts)


def _library_imports(path: Path) -> set[str]:
    """The hsv_components modules (relative dotted names) a library file imports, anywhere in it."""
    package = _module_name(path).split(".")[:-1] if path.name != "__init__.py" else \
        _module_name(path).split(".") if _module_name(path) else []
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "hsv_components" or node.module.startswith("hsv_components.")):
                mod = node.module[len("hsv_components."):] if "." in node.module else ""
            else:
                continue
            for a in node.names:  # "from . import x" imports the module x
                sub = f"{mod}.{a.name}" if mod else a.name
                out.add(sub if (LIB / Path(*sub.split("."))).with_suffix(".py").exists()
                        or (LIB / Path(*sub.split("."))).is_dir() else mod)
        elif isinstance(node, ast.Import):
            out.update(a.name[len("hsv_components."):] for a in node.names
                       if a.name.startswith("hsv_components."))
    return out


def test_the_sub_packages_are_layered():
    """base -> physics -> operating_points -> design_model -> control -> analysis, one way."""
    assert {p.name for p in LIB.iterdir() if p.is_dir() and (p / "__init__.py").exists()} == set(LAYERS[1:])
    offenders = []
    for p in LIB.rglob("*.py"):
        own = LAYERS.index(_layer_of(_module_name(p)))
        for mod in _library_imports(p):
            if LAYERS.index(_layer_of(mod)) > own:
                offenders.append(f"{p.relative_to(ROOT)} ({LAYERS[own]}) imports {mod}")
    assert offenders == []


def test_every_library_import_names_a_module_that_exists():
    """Relative and absolute imports of hsv_components name real modules (an import inside a
    function, run only on some path, fails only when that path runs)."""
    missing = []
    for p in LIB.rglob("*.py"):
        for mod in _library_imports(p):
            where = LIB / Path(*mod.split(".")) if mod else LIB
            if not (where.with_suffix(".py").exists() or (where / "__init__.py").exists()):
                missing.append(f"{p.relative_to(ROOT)} imports {mod or 'hsv_components'}")
    assert missing == []


def test_gas_dynamics_and_atmosphere_sit_below_the_vehicle_model():
    """atmosphere and gasdynamics import nothing of the physics layer but each other (one-way
    pipeline); the base modules import no sub-package at all (the layering test)."""
    for name in PHYSICS_FOUNDATIONS:
        where = LIB / "physics" / name  # a module or a package of modules
        files = sorted(where.rglob("*.py")) if where.is_dir() else [where.with_suffix(".py")]
        assert files and all(f.exists() for f in files), name
        for f in files:
            upper = {m for m in _library_imports(f)
                     if _layer_of(m) != "base" and m.split(".")[1] not in PHYSICS_FOUNDATIONS}
            assert upper == set(), f"{f.relative_to(ROOT)} imports {sorted(upper)}"


#: attributes with a leading underscore that are public API of the standard library
_PUBLIC_UNDERSCORE = {"_asdict", "_replace", "_fields", "_make", "_field_defaults"}


def _defined_private_names(tree: ast.AST) -> set[str]:
    """The underscore names a module defines: functions, classes, assigned names and attributes."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Call) and getattr(node.func, "id", None) in ("setattr",) or (
                isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "__setattr__"):
            if len(node.args) >= 2 and isinstance(node.args[1], ast.Constant):
                names.add(node.args[1].value)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("_"):
            names.add(node.value)  # __slots__, STATE_ATTRIBUTES and the like
    return {n for n in names if isinstance(n, str) and n.startswith("_")}


#: private names of third-party packages the library builds on, each with its reason (the
#: package is pinned in pyproject.toml, so the name cannot move under us)
_THIRD_PARTY_PRIVATE = {
    ("numba.core.caching", "_CacheLocator"): "the base class of the kernel cache's own locator (hsv_components.jit)",
}


def test_no_private_access_across_modules():
    """No ``from m import _name`` of another module, and no ``obj._name`` (obj not self or cls)
    unless this module itself defines ``_name``: modules talk through their public faces.  A
    third-party private name needs its entry in :data:`_THIRD_PARTY_PRIVATE`."""
    offenders = []
    for p in list(LIB.rglob("*.py")) + list((ROOT / "fmus").rglob("*.py")):
        tree = ast.parse(p.read_text())
        own = _defined_private_names(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                for a in node.names:
                    if (a.name.startswith("_") and not a.name.startswith("__")
                            and (node.module, a.name) not in _THIRD_PARTY_PRIVATE):
                        offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: imports {a.name}")
            elif (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                  and not node.attr.startswith("__") and node.attr not in _PUBLIC_UNDERSCORE):
                if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                    continue
                if node.attr not in own:
                    offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert offenders == []


def _thesis_literals(tree: ast.AST) -> list[tuple[int, str]]:
    """The thesis-table values spelled as literals: the nominal condition (8.89, 104,007 ft,
    31,701.3 m), the Table 2.1 limits (15 deg of elevator, phi 0.1 .. 1.1) and the Table 2.2
    envelope (M 8 .. 12, 85,000 .. 135,000 ft)."""
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) is float and node.value in (
                8.89, 104_007.0, 31_701.3, 31_701.3336):
            hits.append((node.lineno, repr(node.value)))
        elif isinstance(node, ast.Constant) and node.value == 104_007:
            hits.append((node.lineno, repr(node.value)))
        elif isinstance(node, (ast.Tuple, ast.List)) or isinstance(node, ast.Compare):
            values = [e.value for e in (node.elts if not isinstance(node, ast.Compare)
                                        else [node.left, *node.comparators])
                      if isinstance(e, ast.Constant)]
            if values[:1] == [0.1] and 1.1 in values or values == [8.0, 12.0]:
                hits.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
            operands = [node.left, node.right]
            consts = [e.value for e in operands if isinstance(e, ast.Constant)]
            names = [getattr(e, "id", None) for e in operands]
            if ("DEG" in names and consts and abs(consts[0]) == 15.0
                    or "FT" in names and consts and consts[0] in (85_000.0, 135_000.0, 104_007.0)):
                hits.append((node.lineno, ast.unparse(node)))
    return hits


#: the same number meaning another fact: (file, spelling) -> why it is not the thesis table's
_OTHER_FACTS = {("hsv_components/physics/atmosphere.py", "85000.0 * FT"):
                "the reference altitude of Parker's exponential atmosphere, not the envelope's floor"}


def test_thesis_table_values_are_spelled_only_in_thesis():
    """The thesis's nominal condition, Table 2.1 limits and Table 2.2 envelope have one home,
    hsv_components/thesis.py; the library and the FMU scripts import them from there."""
    offenders = []
    for p in list(LIB.rglob("*.py")) + list((ROOT / "fmus").rglob("*.py")):
        if p == LIB / "thesis.py":
            continue
        rel = p.relative_to(ROOT).as_posix()
        offenders += [f"{rel}:{line}: {text}" for line, text in _thesis_literals(ast.parse(p.read_text()))
                      if (rel, text) not in _OTHER_FACTS]
    assert offenders == []


def test_the_rule_finds_thesis_literals():
    """The literal finder sees each spelling the rule is about (a rule that finds nothing checks
    nothing)."""
    src = ("a = 8.89\nb = 104_007.0 * FT\nc = 31701.3\nd = (-15.0 * DEG, 15.0 * DEG)\ne = (0.1, 1.1)\n"
           "f = 0.1 <= x <= 1.1\ng = (8.0, 12.0)\nh = 135_000.0 * FT\nok = (0.1, 0.5)\n")
    assert sorted({line for line, _ in _thesis_literals(ast.parse(src))}) == [1, 2, 3, 4, 5, 6, 7, 8]


def test_every_public_function_and_class_of_the_library_is_documented():
    """Every public module-level function and class of hsv_components, and every public method
    of a public class, has a docstring (numpydoc on the public functions)."""
    offenders = []
    for p in LIB.rglob("*.py"):
        tree = ast.parse(p.read_text())
        if not ast.get_docstring(tree):
            offenders.append(f"{p.relative_to(ROOT)}: module")
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                if not ast.get_docstring(node):
                    offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: {node.name}")
                if isinstance(node, ast.ClassDef):
                    for item in node.body:
                        if (isinstance(item, ast.FunctionDef) and not item.name.startswith("_")
                                and not ast.get_docstring(item)):
                            offenders.append(f"{p.relative_to(ROOT)}:{item.lineno}: {node.name}.{item.name}")
    assert offenders == []


def test_the_library_has_no_command_line_tools():
    """Tools with a ``main()``, argument parsing or printing belong to the CLI layer
    (orchestration), not to the library."""
    offenders = []
    for p in LIB.rglob("*.py"):
        tree = ast.parse(p.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print":
                offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: print")
            elif isinstance(node, ast.FunctionDef) and node.name == "main":
                offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: main()")
            elif isinstance(node, (ast.Import, ast.ImportFrom)) and any(
                    a.name == "argparse" for a in node.names) or (
                    isinstance(node, ast.ImportFrom) and node.module == "argparse"):
                offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: argparse")
    assert offenders == []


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


def test_pyproject_lists_every_package():
    """The wheel ships every sub-package (pyproject.toml lists its packages explicitly)."""
    import tomllib
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("hsv_components", "orchestration", "fmus")
             for p in (ROOT / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert found - listed == set()


def _numpydoc_missing(roots) -> list[str]:
    """Public module-level functions with arguments whose docstring has no numpydoc
    ``Parameters`` section (the header and its dashed underline)."""
    missing = []
    for root in roots:
        for p in sorted((ROOT / root).rglob("*.py")):
            for node in ast.parse(p.read_text()).body:
                if isinstance(node, ast.FunctionDef) and not node.name.startswith("_"):
                    if [a for a in node.args.args if a.arg not in ("self", "cls")]:
                        doc = ast.get_docstring(node) or ""
                        if not re.search(r"^Parameters\n-{5,}$", doc, flags=re.M):
                            missing.append(f"{p.relative_to(ROOT)}:{node.lineno}: {node.name}")
    return missing


def test_public_functions_have_numpydoc_parameters():
    """Every public module-level function that takes arguments, in the library and in the
    orchestration layer, documents them in a numpydoc ``Parameters`` section."""
    assert _numpydoc_missing(("hsv_components", "orchestration")) == []
