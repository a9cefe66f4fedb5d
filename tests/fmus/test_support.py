"""hsv_fmu_support without an FMU: units, tables, snapshots, contract, stop codes, the XML patch."""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hsv_components.errors import (DetachedShockError, EnvelopeError, InputLimitError,
                                   OutOfDomainError, ThermalChokingError)
from hsv_fmu_support.model_description import patch
from hsv_fmu_support.runtime import MANIFEST_NAME, package_hash, shared_package_mismatches
from hsv_fmu_support.slave import StepClock
from hsv_fmu_support.state import (Snapshot, deep_copy, from_jsonable, state_from_bytes, state_to_bytes,
                                   to_jsonable)
from hsv_fmu_support.stop_codes import stop_code
from hsv_fmu_support.table import INPUTS, PARAMETERS, VarSpec, boolean, check_table, real
from hsv_fmu_support.units import unit_for_name


@pytest.mark.parametrize("name, unit", [
    ("velocity_m_s", "m/s"), ("alpha_rad", "rad"), ("pitch_rate_rad_s", "rad/s"), ("altitude_m", "m"),
    ("eta1_dot_m_s", "m/s"), ("dynamic_pressure_Pa", "Pa"), ("thrust_N_m", "N/m"),
    ("pitch_moment_N_m_m", "N.m/m"), ("internal_step_max_s", "s"), ("fuel_air_ratio_rate_1_s", "1/s"),
    ("q_rad_s2", "rad/s2"), ("a_m_s2", "m/s2"), ("wall_temperature_K", "K"), ("mass_kg", "kg"),
    ("mach", None), ("fuel_air_ratio", None), ("choking_ratio", None), ("stop_code", None), ("_m", None),
])
def test_unit_from_the_name_suffix(name, unit):
    u = unit_for_name(name)
    assert (u.name if u else None) == unit


def test_base_units_are_si():
    assert unit_for_name("x_Pa").base_unit_attributes() == {"kg": "1", "m": "-1", "s": "-2"}
    assert unit_for_name("x_rad_s").base_unit_attributes() == {"s": "-1", "rad": "1"}


@pytest.mark.parametrize("kwargs, match", [
    (dict(name="x_m", type="Float", causality="output", description="d"), "type='Float'"),
    (dict(name="x_m", type="Real", causality="local", description="d"), "causality='local'"),
    (dict(name="x_m", type="Real", causality="output", description=" "), "a description is required"),
    (dict(name="x_m", type="Real", causality="input", description="d"), "needs a start value"),
    (dict(name="x_m", type="Real", causality="output", description="d", start=1.0), "take no start"),
    (dict(name="b", type="Boolean", causality="output", description="d", min=0), "min/max only"),
    (dict(name="x_m", type="Real", causality="output", description="d", min=2.0, max=1.0), "min=2.0 > max"),
])
def test_varspec_rejects_bad_entries(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VarSpec(**kwargs)


def test_check_table_rejects_duplicates_and_unknown_dependencies():
    a = real("u_m", "input", "an input", start=0.0)
    with pytest.raises(ValueError, match=r"duplicate variable names \['u_m'\]"):
        check_table((a, a))
    with pytest.raises(ValueError, match=r"depends_on \['v_m'\], which are not inputs"):
        check_table((a, real("y_m", "output", "an output", depends_on=("v_m",))))
    check_table((a, real("y_m", "output", "an output", depends_on=("u_m",),
                         initial_depends_on=(PARAMETERS, INPUTS))))


def test_snapshots_are_deep_exact_and_json():
    x = np.array([1.0 / 3.0, -0.0, 1e-300, math.pi, math.nan])
    state = {"x": x, "u": (0.1, 0.2), "n": 3, "flag": True, "s": "a", "nested": {"y": np.eye(2)}}
    snap = to_jsonable(state)
    x[0] = 99.0  # the snapshot does not alias the live array
    back = from_jsonable(state_from_bytes(state_to_bytes(snap)))
    assert back["x"][0] == 1.0 / 3.0 and back["x"].dtype == np.float64
    assert np.array_equal(back["x"][1:], np.array([-0.0, 1e-300, math.pi, math.nan]), equal_nan=True)
    assert math.copysign(1.0, back["x"][1]) == -1.0
    assert back["u"] == (0.1, 0.2) and back["nested"]["y"].shape == (2, 2)
    assert from_jsonable(snap)["x"] is not from_jsonable(snap)["x"]  # fresh arrays each time
    with pytest.raises(TypeError, match="cannot snapshot a object"):
        to_jsonable({"bad": object()})


def test_deep_copy_keeps_types_and_never_aliases():
    x = np.array([1.0, 2.0])
    inner = [1.0, [2.0, 3.0]]
    state = {"x": x, "l": inner, "t": (0.1, 0.2), "tx": (x, 1.0), "d": {"a": [4.0]}, "n": None}
    c = deep_copy(state)
    assert c["t"] is state["t"]  # a tuple of scalars is immutable: shared
    x[0], inner[1][0], state["d"]["a"][0] = 9.0, 9.0, 9.0
    assert c["x"][0] == 1.0 and c["l"] == [1.0, [2.0, 3.0]] and c["d"] == {"a": [4.0]}
    assert type(c["tx"]) is tuple and c["tx"][0] is not x and c["tx"][0][0] == 1.0
    assert deep_copy(np.float64(2.5)) == 2.5 and deep_copy(np.int32(3)) == 3  # numpy scalars: immutable
    with pytest.raises(TypeError, match="cannot snapshot a object"):
        deep_copy({"bad": object()})


def test_snapshot_serialized_layout_round_trip():
    snap = Snapshot("Fmu", 1, "step", False, True, (1.5, 3, None), ("a", "b"), (1.0, "s"), ("_x",),
                    (np.array([0.5, -0.0]),))
    d = state_from_bytes(state_to_bytes(snap.to_dict()))
    assert d["phase"] == "step" and d["variables"] == {"a": 1.0, "b": "s"}
    back = Snapshot.from_dict(d, ("a", "b"), ("_x",))
    assert (back.fmu, back.phase, back.clock, back.values) == ("Fmu", "step", (1.5, 3, None), (1.0, "s"))
    assert back.outputs_stale is True and np.array_equal(back.internal[0], snap.internal[0])
    assert math.copysign(1.0, back.internal[0][1]) == -1.0
    with pytest.raises(KeyError, match=r"lacks \['c'\]"):
        Snapshot.from_dict(d, ("a", "b", "c"), ("_x",))


@pytest.mark.parametrize("t, h, match", [
    (0.0, 0.0, "communicationStepSize=0.0 must be a finite number > 0"),
    (0.0, math.inf, "must be a finite number > 0"),
    (0.0, math.nan, "must be a finite number > 0"),
    (0.5, 0.1, "currentCommunicationPoint=0.5 s, expected 1.0 s"),
    (1.0 + 1e-9, 0.1, "expected 1.0 s"),
    (1.0, 1.5, "ends at 2.5 s, after the stop time 2.0 s"),
])
def test_step_clock_contract(t, h, match):
    clock = StepClock(0.0, stop_time_s=2.0)
    clock.advance(0.0, 1.0)
    with pytest.raises(ValueError, match=match):
        clock.check("plant", t, h)


def test_step_clock_tolerates_master_rounding():
    clock = StepClock(0.0, stop_time_s=1.0)
    for k in range(10):
        clock.check("plant", k * 0.1, 0.1)  # k*0.1 differs from the running sum by ulps
        clock.advance(k * 0.1, 0.1)
    assert clock.steps == 10 and clock.t_end_s == pytest.approx(1.0)
    assert StepClock.from_dict(clock.to_dict()).to_dict() == clock.to_dict()


@pytest.mark.parametrize("exc, code", [
    (EnvelopeError("mach", 13.0, 8.0, 12.0), 1), (InputLimitError("elevator_rad", 1.0, -0.26, 0.26), 2),
    (ThermalChokingError("choking_ratio", 1.1, 0.0, 1.0), 3), (DetachedShockError("d", 1.0), 4),
    (OutOfDomainError("cowl_lip_x_m", 1.0, 6.0, 19.0), 6),
])
def test_stop_codes(exc, code):
    assert stop_code(exc) == code


def test_stop_code_of_a_non_domain_error_is_a_type_error():
    with pytest.raises(TypeError, match="not an OutOfDomainError"):
        stop_code(ValueError("x"))


_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="T" guid="g">
  <CoSimulation modelIdentifier="T"/>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="1"/>
  <ModelVariables>
    <ScalarVariable name="u_rad" valueReference="0" causality="input" variability="continuous"><Real start="0.1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="y_m_s" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="z_rad" valueReference="3" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3"/><Unknown index="4"/></Outputs></ModelStructure>
</fmiModelDescription>"""


def test_patch_writes_units_ranges_structure_and_experiment():
    table = (real("u_rad", "input", "in", start=0.1, min=-1.0, max=1.0),
             real("k", "parameter", "gain", start=1.0 / 3.0),
             real("y_m_s", "output", "out"),
             real("z_rad", "output", "fed through", depends_on=("u_rad",), initial_depends_on=(PARAMETERS, INPUTS)))
    root = ET.fromstring(patch(_XML.encode(), table, stop_time=5.0, step_size=0.02))
    assert [c.tag for c in root] == ["CoSimulation", "UnitDefinitions", "LogCategories", "DefaultExperiment",
                                     "ModelVariables", "ModelStructure"]
    assert {u.get("name") for u in root.find("UnitDefinitions")} == {"m/s", "rad"}
    reals = {sv.get("name"): sv.find("Real").attrib for sv in root.iter("ScalarVariable")}
    assert reals["u_rad"] == {"start": "0.1", "unit": "rad", "min": "-1.0", "max": "1.0"}
    assert reals["k"]["start"] == repr(1.0 / 3.0) and "unit" not in reals["k"]
    outs = [u.attrib for u in root.find("ModelStructure/Outputs")]
    assert outs == [{"index": "3", "dependencies": ""}, {"index": "4", "dependencies": "1"}]
    init = [u.attrib for u in root.find("ModelStructure/InitialUnknowns")]
    assert init == [{"index": "3", "dependencies": "2"}, {"index": "4", "dependencies": "1 2"}]
    assert root.find("DefaultExperiment").attrib == {"startTime": "0.0", "stopTime": "5.0", "stepSize": "0.02"}
    with pytest.raises(ValueError, match=r"differ in \['k'\]"):
        patch(_XML.encode(), tuple(v for v in table if v.name != "k"))


def test_shared_package_check_names_a_foreign_copy(tmp_path):
    import hsv_components
    from pathlib import Path
    assert shared_package_mismatches(tmp_path) == []  # no manifest: nothing to compare
    real_hash = package_hash(Path(hsv_components.__file__).parent)
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"hsv_components_sha256": real_hash}))
    assert shared_package_mismatches(tmp_path) == []
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"hsv_components_sha256": "0" * 64}))
    (msg,) = shared_package_mismatches(tmp_path)
    assert "package hsv_components is already loaded from" in msg and "000000000000" in msg


def test_boolean_spec_defaults():
    b = boolean("flag", "parameter", "a switch", start=True)
    assert b.initial_value is True and b.initial_depends_on == (PARAMETERS,)


def test_fixed_and_tunable_parameters_in_a_slave_used_directly():
    """The base class without PythonFMU's C++ side: which parameters can change after init."""
    from hsv_fmu_support.slave import HsvSlave

    class Gain(HsvSlave):
        VARIABLES = (real("u", "input", "in", start=1.0), real("k_1_s", "parameter", "gain", start=2.0,
                                                              tunable=True),
                     real("offset", "parameter", "offset", start=0.5), real("y", "output", "out"))
        changed: list = []

        def initialize(self):
            self.y = self.k_1_s * self.u + self.offset

        def step(self, t, h):
            self.y = self.k_1_s * self.u + self.offset
            return True

        def on_tunable_changed(self, names):
            self.changed.append(names)

    g = Gain(instance_name="g")
    assert [v.variability.name for v in g.vars.values()] == ["continuous", "tunable", "fixed", "continuous"]
    g.setup_experiment(0.0)
    g.enter_initialization_mode()
    g.set_real([1, 2], [3.0, 1.0])
    assert g.get_real([3]) == [4.0]  # an initial unknown, computed on demand
    g.exit_initialization_mode()
    g.set_real([1], [5.0])
    assert g.changed == [["k_1_s"]]
    assert g.do_step(0.0, 0.1) and g.get_real([3]) == [6.0]
    with pytest.raises(ValueError, match="parameter offset is fixed"):
        g.set_real([2], [0.0])
    with pytest.raises(ValueError, match="y is an output"):
        g.set_real([3], [0.0])
    with pytest.raises(TypeError, match=r"valueReference\(s\) \[9\] are not Real"):
        g.get_real([9])
    with pytest.raises(ValueError, match="only parameters can be tunable"):
        real("x", "input", "in", start=0.0, tunable=True)


def test_fast_get_and_set_paths_keep_the_rules_in_a_slave_used_directly():
    """The cached Real setter and the REAL_BLOCK getters: same values and the same refusals as
    the checked paths, in every phase (PythonFMU's C++ side calls exactly these methods)."""
    from hsv_fmu_support.slave import HsvSlave

    class Block(HsvSlave):
        VARIABLES = (real("u", "input", "in", start=1.0),
                     real("k_1_s", "parameter", "gain", start=2.0, tunable=True),
                     real("y0", "output", "out 0"), real("y1", "output", "out 1"),
                     real("y2", "output", "out 2"), real("z", "output", "not in the block"))
        REAL_BLOCK = ("y0", "y1", "y2")
        changed: list = []

        def initialize(self):
            self.step(0.0, 0.0)
            self.z = -1.0

        def step(self, t, h):
            self._real_block[:] = [self.u, self.k_1_s * self.u, self.u + h]
            return True

        def on_tunable_changed(self, names):
            self.changed.append(names)

    b = Block(instance_name="b")
    assert "y1" not in b.__dict__ and isinstance(type(b).__dict__["y1"], property)
    b.setup_experiment(0.0)
    b.enter_initialization_mode()
    b.set_real([0], [3.0])
    b.set_real([0], [4.0])  # not cached before the step phase: it keeps marking init pending
    assert b.get_real([2, 3, 4]) == [4.0, 8.0, 4.0]
    init_snap = b._get_fmu_state()
    b.exit_initialization_mode()
    for _ in range(2):  # the second round takes the cached paths
        b.set_real([0], [5.0])
        assert b.do_step(b.time_s, 0.5)
        assert b.get_real([2, 3, 4]) == [5.0, 10.0, 5.5] == [b.y0, b.y1, b.y2]
        assert b.get_real([4, 2]) == [5.5, 5.0] and b.get_real([3]) == [10.0]
        assert b.get_real([5, 3, 0]) == [-1.0, 10.0, 5.0] and b.get_real([]) == []
    b.set_real([1], [3.0])  # a tunable: never cached, the hook runs every time
    b.set_real([1], [3.0])
    assert b.changed == [["k_1_s"], ["k_1_s"]]
    with pytest.raises(ValueError, match="y0 is an output"):
        b.set_real([2], [0.0])
    snap = b._get_fmu_state()
    b.set_real([0], [7.0])
    assert b.do_step(b.time_s, 0.5) and b.get_real([2]) == [7.0]
    b._set_fmu_state(snap)
    assert b.get_real([2, 3, 4]) == [5.0, 10.0, 5.5] and b.u == 5.0
    b._set_fmu_state(init_snap)  # back in initialization mode: an input re-initializes again
    b.set_real([0], [9.0])
    assert b.get_real([2, 3]) == [9.0, 18.0]  # k_1_s of the snapshot

    class Bad(Block):
        REAL_BLOCK = ("y0", "u")

    with pytest.raises(RuntimeError, match=r"Bad.REAL_BLOCK: \['u'\] must be distinct Real outputs"):
        Bad(instance_name="bad")
