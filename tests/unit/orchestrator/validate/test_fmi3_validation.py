"""FMI 3.0 FMUs as scenario components: every Reference FMU validates alone as an FMI 2.0 FMU does
(with the same notes for defaults), clocks are refused in one line; values of every FMI 3 type are
typed and range-checked, arrays given as lists; only what FMI 3.0 lets an importer set can be set;
connections join one type and shape, with the conversions across types and versions stated."""

from __future__ import annotations

import dataclasses
import zipfile

import numpy as np
import pytest

from orchestrator import cli
from orchestrator.errors import ScenarioError
from orchestrator.fmi.model_description import binary_problem, read_model_info
from orchestrator.formats.overrides import parse_assignments
from orchestrator.loading import load_scenario, parse_scenario
from orchestrator.model.graph import algebraic_loops
from orchestrator.model.values3 import FLOAT32_OVERFLOW, FLOAT32_UNDERFLOW
from tests.fixtures.mixed_fmi3 import mixed, scenario_text
from tests.fixtures.reference_fmus3 import CS_MODELS, REFERENCE3, fmu

pytestmark = pytest.mark.skipif(not REFERENCE3.is_dir(), reason=f"no FMI 3.0 Reference FMUs in {REFERENCE3}")


def problems(text: str, tmp_path) -> list[str]:
    """The problems of a scenario, without the file name each starts with."""
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, tmp_path / "s.toml")
    return [line.split(": ", 1)[1] for line in caught.value.problems]


def alone(name: str, parameters: dict) -> str:
    return scenario_text({"f": (fmu(name), parameters)})


@pytest.mark.parametrize("name", [*CS_MODELS, "Roberts"])
def test_every_co_simulation_reference_fmu_validates_alone_with_the_notes_an_fmi2_fmu_gets(name, capsys):
    assert cli.main(["validate", str(fmu(name))]) == 0
    err = capsys.readouterr().err
    if name in ("Feedthrough", "Resource", "StateSpace"):  # no stepSize: their fixedInternalStepSize, as fmpy
        fixed = {"Feedthrough": "0.1", "Resource": "1", "StateSpace": "1"}[name]
        assert err == (f"note: {fmu(name)}: step {fixed} s, the fixedInternalStepSize of {name}, as fmpy simulate "
                       "takes it (no DefaultExperiment gives a stepSize)\n")
    elif name == "Roberts":  # 1e-3 s does not divide its 1e8 - 1e-5 s run: fmpy's auto_interval
        assert err == (f"note: {fmu(name)}: its DefaultExperiment gives no stepSize: step 100000 s (fmpy's "
                       "auto_interval: 1000 steps), as fmpy simulate takes them\n")
    else:
        assert err == ""


def test_clocks_are_refused_in_one_line_by_validate_and_run(capsys, tmp_path):
    path = fmu("Clocks")
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "out")]):
        assert cli.main(command) == 2
        assert capsys.readouterr().err == (f"error: {path}: components.Clocks.fmu: {path}: clocks (Scheduled "
                                           "Execution) are not supported\n")
    assert not (tmp_path / "out").exists()


EXTREMES = {"Int8": (-128, 127), "UInt8": (0, 255), "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
            "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1),
            "UInt64": (0, 2**64 - 1)}


@pytest.mark.parametrize("fmi_type", EXTREMES)
def test_each_integer_type_takes_its_range_exactly_and_nothing_beyond(fmi_type, tmp_path):
    low, high = EXTREMES[fmi_type]
    for value in (low, high):
        scenario = parse_scenario(alone("Feedthrough", {f"{fmi_type}_input": value}), tmp_path / "s.toml")
        typed = scenario.components["f"].parameters[f"{fmi_type}_input"]
        assert typed == value and type(typed) is int
    for value in (low - 1, high + 1):
        assert problems(alone("Feedthrough", {f"{fmi_type}_input": value}), tmp_path) == [
            f"components.f.parameters.{fmi_type}_input: f.{fmi_type}_input ({fmi_type}) = {value} is outside the "
            f"{fmi_type} range [{low}, {high}]"]
    assert problems(alone("Feedthrough", {f"{fmi_type}_input": 1.5}), tmp_path)[0].endswith(
        "must be an integer, got 1.5")


@pytest.mark.parametrize("variable, value, typed", [
    ("Float32_continuous_input", 0.1, 0.1),  # as given: the setter rounds it to single precision
    ("Float32_continuous_input", float(np.finfo(np.float32).max), float(np.finfo(np.float32).max)),
    ("Float32_continuous_input", -2.0**-149, -2.0**-149),  # the smallest subnormal
    # the doubles next to where Float32 overflows and underflows: rounded to its largest and smallest
    ("Float32_continuous_input", float(np.nextafter(FLOAT32_OVERFLOW, 0)), float(np.nextafter(FLOAT32_OVERFLOW, 0))),
    ("Float32_continuous_input", float(np.nextafter(FLOAT32_UNDERFLOW, 1)), float(np.nextafter(FLOAT32_UNDERFLOW, 1))),
    ("Float64_continuous_input", 1e300, 1e300),
    ("Float64_fixed_parameter", 3, 3.0),
    ("Boolean_input", True, True),
    ("String_input", "héllo", "héllo"),
    ("Binary_input", "0a1bFF", b"\x0a\x1b\xff"),
    ("Binary_input", "", b""),
    ("Enumeration_input", "Option 2", 2),
    ("Enumeration_input", 1, 1),
])
def test_values_of_the_other_types_are_typed_for_their_setter(variable, value, typed, tmp_path):
    scenario = parse_scenario(alone("Feedthrough", {variable: value}), tmp_path / "s.toml")
    found = scenario.components["f"].parameters[variable]
    assert found == typed and type(found) is type(typed)


@pytest.mark.parametrize("variable, value, message", [
    ("Float32_continuous_input", 1e39, "(Float32) = 1e+39 is beyond the Float32 range (|x| <= 3.40282347e+38)"),
    ("Float32_continuous_input", FLOAT32_OVERFLOW, "(Float32) = 3.4028235677973366e+38 is beyond the Float32 range"),
    ("Float32_continuous_input", FLOAT32_UNDERFLOW, "(Float32) = 7.006492321624085e-46 is too small for a Float32"),
    ("Float64_continuous_input", float("inf"), "(Float64) must be finite, got inf"),
    ("Float64_continuous_input", "1", "(Float64) must be a number, got '1'"),
    ("Boolean_input", 1, "(Boolean) must be true or false, got 1"),
    ("String_input", 3, "(String) must be a string, got 3"),
    ("Binary_input", "0a1", '(Binary) must be hex digits, two per byte (e.g. "0a1b"), got \'0a1\''),
    ("Binary_input", "zz", '(Binary) must be hex digits, two per byte (e.g. "0a1b"), got \'zz\''),
    ("Enumeration_input", "Option 3", "(Enumeration) 'Option 3' is not an item of Option (Option 1=1, Option 2=2)"),
    ("Enumeration_input", 3, "(Enumeration) = 3 is not the value of an item of Option (Option 1=1, Option 2=2)"),
])
def test_values_a_type_cannot_hold_are_refused_naming_type_and_value(variable, value, message, tmp_path):
    found = problems(alone("Feedthrough", {variable: value}), tmp_path)
    assert len(found) == 1 and found[0].startswith(f"components.f.parameters.{variable}: f.{variable} {message}")
    # the bounds are where the C conversion (numpy's) rounds to infinity and zero
    assert np.float32(np.nextafter(FLOAT32_OVERFLOW, 0)) == np.finfo(np.float32).max
    assert np.float32(np.nextafter(FLOAT32_UNDERFLOW, 1)) == np.float32(2.0**-149)
    with np.errstate(over="ignore"):
        assert np.float32(FLOAT32_OVERFLOW) == np.inf and np.float32(FLOAT32_UNDERFLOW) == 0.0


@pytest.mark.parametrize("name, variable, message", [
    ("StateSpace", "m", "f.m is a structural parameter (it sizes arrays): Configuration Mode is not supported"),
    ("Feedthrough", "Int8_output", 'f.Int8_output is an output with initial="calculated"; FMI 3.0 allows a start '
                                   'value only on an input or on a variable with initial="exact" or "approx"'),
    ("Dahlquist", "der(x)", 'f.der(x) is a local with initial="calculated"; FMI 3.0 allows'),
    ("BouncingBall", "v_min", 'f.v_min is a constant (variability="constant"); FMI 3.0 forbids setting it'),
    ("Dahlquist", "time", "f.time is the independent variable (time); FMI 3.0 forbids setting it"),
])
def test_only_what_fmi3_lets_an_importer_set_can_be_set(name, variable, message, tmp_path):
    found = problems(alone(name, {variable: 1}), tmp_path)
    assert len(found) == 1 and found[0].startswith(f"components.f.parameters.{variable}: {message}")


def test_settable_variables_of_fmi3_fmus(tmp_path):
    scenario = parse_scenario(scenario_text({"b": (fmu("BouncingBall"), {"g": -9.0, "e": 0.8, "h": 2.0}),
                                             "d": (fmu("Dahlquist"), {"k": 2})}), tmp_path / "s.toml")
    assert dict(scenario.components["b"].parameters) == {"g": -9.0, "e": 0.8, "h": 2.0}
    assert problems(alone("BouncingBall", {"e": 0.4}), tmp_path) == [
        "components.f.parameters.e: f.e (Float64) = 0.4 is below its min 0.5 (modelDescription)"]


def test_arrays_take_lists_flat_or_nested_by_shape(tmp_path):
    parameters = {"x0": [1, 2.5, 3], "A": [[1, 0, 0], [0, 2, 0], [0, 0, 3]], "B": [1, 0, 0, 0, 1, 0, 0, 0, 1],
                  "u": [0.5, 0.25, 0.125]}
    scenario = parse_scenario(alone("StateSpace", parameters), tmp_path / "s.toml")
    values = scenario.components["f"].parameters
    assert values["x0"] == (1.0, 2.5, 3.0) and values["A"] == (1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0)
    assert all(type(v) is float for v in values["A"]) and values["B"][4] == 1.0 and values["u"][2] == 0.125


@pytest.mark.parametrize("value, message", [
    ([1, 2], "is an array of 3 values: give a list of 3 values, got 2"),
    (1.0, "is an array of 3 values: give a list of 3 values, got 1.0"),
    ([1, "a", 3], "value x0[2] must be a number, got 'a'"),
    ([[1, 2, 3]], "is an array of shape 3: give a list of 3 values"),
])
def test_a_value_that_is_not_the_arrays_is_refused_naming_the_element(value, message, tmp_path):
    assert problems(alone("StateSpace", {"x0": value}), tmp_path) == [
        f"components.f.parameters.x0: f.x0 (Float64[3]) {message}"]
    nested = problems(alone("StateSpace", {"A": [[1, 0, 0], [0, 1]]}), tmp_path)
    assert nested == ["components.f.parameters.A: f.A (Float64[3,3]) is an array of shape 3x3: give a list of 9 "
                      "values or lists nested by its shape 3x3"]


def test_set_on_the_command_line_gives_an_array_as_a_toml_list():
    overrides = parse_assignments(["x0=[1, 2, 3]", "u=[[0.5], 1, 2]"])
    assert overrides["x0"] == [1, 2, 3]
    scenario = load_scenario(fmu("StateSpace"), overrides={"x0": overrides["x0"]})
    assert scenario.components["StateSpace"].parameters["x0"] == (1.0, 2.0, 3.0)
    with pytest.raises(ScenarioError, match=r"--set StateSpace.u: StateSpace.u \(Float64\[3\]\) is an array of"):
        load_scenario(fmu("StateSpace"), overrides={"u": overrides["u"]})


def test_record_names_an_array_whole_or_one_element(tmp_path):
    text = scenario_text({"f": (fmu("StateSpace"), {})}, record=["f.y", "f.x[2]", "f.A[3,1]"])
    scenario = parse_scenario(text, tmp_path / "s.toml")
    assert scenario.recorded_columns() == ["f.y[1]", "f.y[2]", "f.y[3]", "f.x[2]", "f.A[3,1]"]
    for wrong in ("f.y[4]", "f.y[0]", "f.y[01]", "f.A[1]", "f.time[1]"):
        found = problems(scenario_text({"f": (fmu("StateSpace"), {})}, record=[wrong]), tmp_path)
        assert found[0].startswith(f"record.variables: f has no variable '{wrong[2:]}'"), wrong
    alone_all = load_scenario(fmu("StateSpace"))
    assert alone_all.recorded_columns() == ["StateSpace.y[1]", "StateSpace.y[2]", "StateSpace.y[3]"]


def test_a_schema_deviation_is_one_warning_naming_it(tmp_path):
    path = tmp_path / "Dahlquist.fmu"
    with zipfile.ZipFile(fmu("Dahlquist")) as source, zipfile.ZipFile(path, "w") as copy:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'variability="fixed" initial="exact" start="1"/>',
                                    b'variability="fixed" initial="exact" start="1"><Annotations><Annotation '
                                    b'type="com.3ds.dymola" order="1"/></Annotations></Float64>')
            copy.writestr(item, data)
    scenario = parse_scenario(scenario_text({"d": (path, {})}), tmp_path / "s.toml")
    assert scenario.warnings == (
        f"{tmp_path / 's.toml'}:3: components.d.fmu: {path.as_posix()}: its modelDescription.xml departs from the "
        "FMI 3.0 schema: line 34: Element 'Annotation', attribute 'order': The attribute 'order' is not allowed.",)


# ---- connections ---------------------------------------------------------------------------------
def connect(c_fmus, tmp_path, connection: str):
    """A scenario of the Reference Feedthrough `f` (and a second one `g`) and C fixtures, with one connection."""
    components = {"f": (fmu("Feedthrough"), {}), "g": (fmu("Feedthrough"), {}), "ss": (fmu("StateSpace"), {}),
                  "tp": (c_fmus["TypesPassThrough"], {}), "lin": (c_fmus["LinearSystem"], {})}
    return parse_scenario(scenario_text(components, [connection]), tmp_path / "s.toml")


@pytest.mark.parametrize("connection", [
    "tp.real_out -> f.Float64_continuous_input", "f.Float64_continuous_output -> lin.u",
    "tp.int_out -> f.Int32_input", "f.Int32_output -> tp.int_in",
    "tp.bool_out -> f.Boolean_input", "f.Boolean_output -> tp.bool_in",
    "tp.string_out -> f.String_input", "f.Binary_output -> g.Binary_input", "f.UInt64_output -> g.UInt64_input",
    "f.Enumeration_output -> g.Enumeration_input", "ss.y -> ss.u",
])
def test_connections_of_one_type_and_shape_need_no_word(c_fmus, tmp_path, connection):
    scenario = connect(c_fmus, tmp_path, connection)
    assert len(scenario.connections) == 1 and scenario.notes == ()
    assert not [w for w in scenario.warnings if ": connections: " in w]  # only unconnected inputs are named


def test_float32_and_float64_convert_with_the_conversion_stated(c_fmus, tmp_path):
    widened = connect(c_fmus, tmp_path, "f.Float32_continuous_output -> g.Float64_continuous_input")
    assert widened.notes == (f'{tmp_path / "s.toml"}:1: connections: "f.Float32_continuous_output -> '
                             'g.Float64_continuous_input": f.Float32_continuous_output -> g.Float64_continuous_input: '
                             "Float32 -> Float64: each value widened exactly",)
    narrowed = connect(c_fmus, tmp_path, "tp.real_out -> f.Float32_continuous_input")  # FMI 2 Real = Float64
    assert [w.split(": ", 4)[-1] for w in narrowed.warnings if ": connections: " in w] == [
        "Float64 -> Float32: each value rounded to single precision (about 7 significant digits; beyond 3.4e38 "
        "infinite)"]


@pytest.mark.parametrize("connection, message", [
    ("f.Int8_output -> g.Int16_input", "f.Int8_output is FMI 3 Int8 and g.Int16_input is FMI 3 Int16"),
    ("f.Int64_output -> tp.int_in", "f.Int64_output is FMI 3 Int64 and tp.int_in is FMI 2 Integer"),
    ("tp.int_out -> f.Float64_continuous_input", "tp.int_out is FMI 2 Integer and f.Float64_continuous_input is "
                                                 "FMI 3 Float64"),
    ("f.Boolean_output -> g.Int8_input", "f.Boolean_output is FMI 3 Boolean and g.Int8_input is FMI 3 Int8"),
    ("f.String_output -> g.Binary_input", "f.String_output is FMI 3 String and g.Binary_input is FMI 3 Binary"),
    ("ss.y -> f.Float64_continuous_input", "ss.y is Float64[3] and f.Float64_continuous_input is Float64; a "
                                           "connection joins values of the same shape"),
])
def test_other_connections_are_refused_naming_both_types(c_fmus, tmp_path, connection, message):
    with pytest.raises(ScenarioError) as caught:
        connect(c_fmus, tmp_path, connection)
    assert caught.value.problems[0].split(": ", 3)[-1].startswith(message), caught.value.problems


def test_direct_feedthrough_of_fmi3_outputs_closes_algebraic_loops(c_fmus, tmp_path):
    components = {"f": (fmu("Feedthrough"), {}), "lin": (c_fmus["Feedthrough"], {})}
    loop = ["f.Float64_continuous_output -> lin.u", "lin.y -> f.Float64_continuous_input"]
    scenario = parse_scenario(scenario_text(components, loop), tmp_path / "s.toml")
    assert [sorted(found.members) for found in algebraic_loops(scenario.components, scenario.connections)] == [
        ["f", "lin"]]
    integers = ["f.Int32_output -> g.Int32_input", "g.Int32_output -> f.Int32_input"]
    found = problems(scenario_text({"f": (fmu("Feedthrough"), {}), "g": (fmu("Feedthrough"), {})}, integers),
                     tmp_path)
    assert found[0] == ("connections: f.Int32_output -> g.Int32_input closes a direct-feedthrough loop with an int32 "
                        "value: only Real loops can be iterated")


def test_the_mixed_scenario_validates_with_no_word_on_its_connections(c_fmus, tmp_path):
    scenario = parse_scenario(mixed(c_fmus), tmp_path / "s.toml")
    assert scenario.notes == () and not [w for w in scenario.warnings if ": connections: " in w]
    assert [c.model.fmi_version for c in scenario.components.values()] == ["2.0", "3.0", "2.0", "2.0", "2.0"]


def test_fmi3_binaries_are_looked_for_under_the_platform_tuple():
    model = read_model_info(fmu("Dahlquist"))
    assert binary_problem(model) is None and "x86_64-linux/Dahlquist.so" in model.binaries
    fmi2_named = dataclasses.replace(model, binaries=("linux64/Dahlquist.so",))
    assert binary_problem(fmi2_named) == "has binaries for linux64 only; this machine needs x86_64-linux"
    windows = dataclasses.replace(model, binaries=("x86_64-windows/Dahlquist.dll",))
    assert binary_problem(windows) == "has binaries for x86_64-windows only; this machine needs x86_64-linux"


def test_a_table_feeds_fmi3_inputs_of_its_column_kinds_and_names_the_others(tmp_path):
    table = tmp_path / "in.csv"
    table.write_text("time,Float64_continuous_input,Int32_input,Boolean_input,Int64_input\n0,1.5,-3,1,7\n")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(fmu("Feedthrough"), inputs=table)
    assert caught.value.problems == [f"{fmu('Feedthrough')}: --input: {table}:1:57: column 'Int64_input': feeds "
                                     "Int64_input (Int64); a table's columns are Real, Integer (Int32), Boolean or "
                                     "Enumeration"]
    table.write_text("time,Float64_continuous_input,Int32_input,Boolean_input\n0,1.5,-3,1\n")
    scenario = load_scenario(fmu("Feedthrough"), inputs=table)
    assert [str(c) for c in scenario.connections] == [
        "input.Float64_continuous_input -> Feedthrough.Float64_continuous_input",
        "input.Int32_input -> Feedthrough.Int32_input", "input.Boolean_input -> Feedthrough.Boolean_input"]


def test_an_alias_has_the_direct_feedthrough_of_its_variable():
    model = read_model_info(fmu("BouncingBall"))  # h_ft: <Alias> of h, in feet
    assert model.variables["h_ft"].value_reference == model.variables["h"].value_reference
    assert model.feedthrough["h_ft"] == model.feedthrough["h"] == frozenset()
