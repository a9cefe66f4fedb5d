"""docs/fmus.md: the fmpy recipe runs, and the interface tables list every variable correctly."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import PLANT, ROOT

DOC = ROOT / "docs" / "fmus.md"


def _recipe() -> str:
    text = DOC.read_text()
    m = re.search(r"<!-- recipe: fmpy -->\s*```python\n(.*?)```", text, re.S)
    assert m is not None, "docs/fmus.md has no '<!-- recipe: fmpy -->' python block"
    return m.group(1)


@pytest.mark.integration
def test_the_fmpy_recipe_runs(fmu_paths, tmp_path):
    (tmp_path / "build").mkdir()
    os.symlink(fmu_paths[PLANT].parent, tmp_path / "build" / "fmus")
    script = tmp_path / "recipe.py"
    script.write_text(_recipe())
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(HSV_COSIM_JIT="0", HSV_COSIM_FMU_LIBRARY_DIR=str(tmp_path / "library"))
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    assert re.search(r"t = 0\.171 s: V = 2\d{3}\.\d+ m/s", out)
    assert "rolled back to t = 0.0 s" in out
    assert "simulate_fmu: 101 rows" in out and "stop_code = 0" in out


def _section_rows(header: str) -> dict[str, tuple[str, str]]:
    """name -> (causality, unit) from the interface table under ``### <header>``."""
    section = DOC.read_text().split(f"### {header}", 1)[1].split("\n#", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[1] in ("input", "output", "parameter"):
            names = re.findall(r"`([A-Za-z0-9_]+)`", cells[0])
            if "…" in cells[0]:  # a range such as `init_eta1_m` … `init_eta3_dot_m_s`
                names += ["init_eta1_dot_m_s", "init_eta2_m", "init_eta2_dot_m_s", "init_eta3_m"]
            for name in names:
                rows[name] = (cells[1], cells[2])
    return rows


@pytest.mark.parametrize("script, cls, header", [
    ("hsv_plant_fmu", "HsvTruthModelPlant", "HsvTruthModelPlant and HsvCdmPlant"),
    ("hsv_cdm_plant_fmu", "HsvCdmPlant", "HsvTruthModelPlant and HsvCdmPlant"),
    ("hsv_actuator_fmu", "HsvActuator", "HsvActuator"),
    ("hsv_sensor_fmu", "HsvSensor", "HsvSensor"),
    ("hsv_zero_dynamics_controller_fmu", "HsvZeroDynamicsController", "HsvZeroDynamicsController"),
])
def test_interface_tables_cover_every_variable(script, cls, header):
    import importlib.util
    from conftest import FMUS_DIR
    from hsv_fmu_support.units import unit_for_name
    # under a private name: the FMUs of this process must import their own script modules
    spec = importlib.util.spec_from_file_location(f"_doc_{script}", FMUS_DIR / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = getattr(module, cls).VARIABLES
    rows = _section_rows(header)
    assert [v.name for v in table if v.name not in rows] == []
    # the plants share one table; the rows of the truth-model plant only say so
    only_truth = {line.split("`")[1] for line in DOC.read_text().splitlines()
                  if line.startswith("| `") and "truth-model plant only" in line}
    assert sorted(set(rows) - {v.name for v in table} - (only_truth if cls == "HsvCdmPlant" else set())) == []
    for v in table:
        causality, units = rows[v.name]
        assert causality == v.causality, v.name
        unit = unit_for_name(v.name) if v.type == "Real" else None
        if unit is not None:
            assert unit.name in units, (v.name, units)
        else:
            assert units in ("–", ""), (v.name, units)
