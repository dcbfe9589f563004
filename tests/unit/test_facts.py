"""One place for each fact: the lists derived from the .msg files, the topic names, the parameter ranges.

Each test derives the fact itself (the .msg through rosbags' own parser, the dataclass fields, the topic table)
and checks every consumer against it; the scans read the package's source (no docstrings) so a second copy
written anywhere later fails here. The last test shows the import contract catches an arrow that runs up.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rig_sim import layout, topics

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("rig_sim", "analysis")


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def _literals(path: Path) -> list[tuple[int, object]]:
    """(line, value) of every str/float constant and every tuple/list/set of str constants, docstrings left out."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    out: list[tuple[int, object]] = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Constant) and id(n) not in docs and isinstance(n.value, (str, float)):
            out.append((n.lineno, n.value))
        elif isinstance(n, (ast.Tuple, ast.List, ast.Set)) and n.elts and all(
                isinstance(e, ast.Constant) and isinstance(e.value, str) for e in n.elts):
            out.append((n.lineno, tuple(e.value for e in n.elts)))
    return out


@functools.cache
def _all_literals() -> tuple[tuple[str, int, object], ...]:
    return tuple((str(p.relative_to(ROOT)), line, v) for p in _sources() for line, v in _literals(p))


def _where(pred) -> list[str]:
    return [f"{path}:{line}" for path, line, v in _all_literals() if pred(v)]


# ------------------------------------------------------------------------------------------ the .msg lists
def test_layout_lists_are_the_msg_definitions_as_rosbags_reads_them() -> None:
    """rig_sim.layout's stdlib parse of the .msg text equals rosbags' parser of the same files."""
    from rig_sim.bag.serde import array_fields
    from rig_sim.bag.serde import layout as msg_layout

    assert layout.SENSOR_CHANNELS == array_fields("rig_interfaces/msg/SensorFrame")
    assert len(layout.SENSOR_CHANNELS) == 9 and layout.ACC_CHANNELS + layout.DISP_CHANNELS == layout.SENSOR_CHANNELS
    assert layout.CORNER_STATE_FIELDS == array_fields("rig_interfaces/msg/CornerState")
    assert layout.BODY_FIELDS == array_fields("rig_interfaces/msg/SuspensionState") == ("heave", "pitch", "roll")
    assert (*layout.POST_ARRAYS, "flags") == array_fields("rig_interfaces/msg/PostBlock")
    posts = tuple(name for name, kind, msgtype in msg_layout("rig_interfaces/msg/ActuatorState")
                  if msgtype == "rig_interfaces/msg/PostBlock")
    assert layout.POSTS == posts == layout.CORNERS == ("fl", "fr", "rl", "rr")
    assert layout.POST_LABELS == ("FL", "FR", "RL", "RR")


def test_every_consumer_uses_the_derived_lists() -> None:
    """The consumers hold the very objects of rig_sim.layout (imported, not copied)."""
    from analysis.summary import compute
    from rig_sim import streams
    from rig_sim.engine import sensors, simulator
    from rig_sim.model import params
    from rig_sim.rig import actuator, profiles

    assert params.SENSOR_NAMES is sensors.CHANNELS is streams.SENSOR_CHANNELS is layout.SENSOR_CHANNELS
    assert sensors.ACC_CHANNELS is layout.ACC_CHANNELS and sensors.DISP_CHANNELS is layout.DISP_CHANNELS
    assert tuple(sensors.CORNER_SOURCES) == layout.SENSOR_CHANNELS  # the corner model's source of every channel
    assert simulator.CORNER_FIELDS is streams.CORNER_STATE_FIELDS is layout.CORNER_STATE_FIELDS
    assert simulator.BODY_FIELDS is layout.BODY_FIELDS and simulator.CORNERS is layout.CORNERS
    assert params.CORNERS is actuator.POST_LABELS is profiles.POSTS is layout.POST_LABELS
    assert streams.POST_FIELDS is layout.POSTS and streams.POST_ARRAYS is layout.POST_ARRAYS
    groups = {name: fields for name, _, fields in compute.CHANNEL_GROUPS}
    assert groups["accelerometers"] is layout.ACC_CHANNELS and groups["string pots"] is layout.DISP_CHANNELS


def test_no_hand_copy_of_posts_channels_or_corner_fields() -> None:
    posts = {frozenset(layout.POSTS), frozenset(layout.POST_LABELS)}
    assert _where(lambda v: isinstance(v, tuple) and frozenset(v) in posts) == []
    # a literal holding every channel, every accelerometer or every body accelerometer, or exactly the string pots
    # (a choice of some channels, e.g. a controller's default, is not a copy of the list)
    chans = (set(layout.SENSOR_CHANNELS), set(layout.ACC_CHANNELS), set(layout.BODY_ACC_CHANNELS))
    assert _where(lambda v: isinstance(v, tuple) and (any(c <= set(v) for c in chans)
                                                      or set(v) == set(layout.DISP_CHANNELS))) == []
    # the compiled corner's output vector is the model's own layout (kernel positions); the simulator takes the
    # message's fields from it by name, so it names every CornerState field and is the one list allowed here
    from rig_sim.model import corner_eqs

    assert set(layout.CORNER_STATE_FIELDS) <= set(corner_eqs.OUTPUTS)
    corner = set(layout.CORNER_STATE_FIELDS)
    copies = _where(lambda v: isinstance(v, tuple) and len(corner & set(v)) >= 6)
    assert [w for w in copies if not w.startswith("rig_sim/model/corner_eqs.py:")] == []


# ------------------------------------------------------------------------------------------ topics, QoS
def test_each_topic_name_is_written_once_in_topics_py() -> None:
    names = {v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str) and v.startswith("/")}
    assert {topics.ACTUATOR, topics.SENSORS, topics.STATE, topics.TEST, topics.STATUS, topics.CLOCK,
            topics.PROGRESS, *topics.DIAGNOSTICS, topics.SERVICE_START} <= names
    found = _where(lambda v: v in names)
    assert found and all(w.startswith("rig_sim/topics.py:") for w in found), [w for w in found if "topics.py" not in w]
    assert len(found) == len(names)  # each one once


def test_qos_is_one_table_and_the_rclpy_profiles_are_made_from_it() -> None:
    pytest.importorskip("rclpy")
    from rig_sim.bag import qos as bag_qos
    from rig_sim.nodes import qos

    assert not [k for k in vars(qos) if k.startswith(("TOPIC_", "SERVICE_"))], "topic aliases in nodes.qos"
    for key, profile in (("stream", qos.STREAM), ("latched", qos.LATCHED), ("clock", qos.CLOCK),
                         ("progress", qos.PROGRESS), ("other", qos.OTHER)):
        spec = topics.QOS[key]
        assert (profile.depth, profile.durability.name.lower(), profile.reliability.name.lower()) == (
            spec["depth"], spec["durability"], spec["reliability"]), key
    for name, (_, spec) in topics.RECORDED.items():
        assert any(spec is s for s in topics.QOS.values()), name
        assert bag_qos.offered_for(name).durability == spec["durability"]


# ------------------------------------------------------------------------------------------ parameters
def test_the_wheelbase_is_the_vehicle_file_fact() -> None:
    from rig_sim.model.params import load_vehicle

    assert load_vehicle().wheelbase == 2.63
    assert _where(lambda v: v == 2.63) == []


def test_node_parameter_tables_are_the_core_dataclass_fields() -> None:
    """Each core field's node parameter carries the field's own FieldSpec and default: one range per field."""
    pytest.importorskip("rclpy")
    from rig_sim.nodes import nodeutil, rig_node
    from rig_sim.rig.description import RigParameters, TestSpec
    from rig_sim.rig.fields import field_specs

    core = {**field_specs(TestSpec), **field_specs(RigParameters)}
    defaults = {**vars(TestSpec()), **vars(RigParameters())}
    table = {p.name: p for p in rig_node.TEST_PARAMETERS + rig_node.RIG_PARAMETERS}
    assert set(table) == set(field_specs(RigParameters)) | set(field_specs(TestSpec)) - {
        "test_id", "start_stamp", "parameters_yaml"}
    for name, p in table.items():
        assert p.spec is core[name] and p.default == defaults[name], name
    assert not [p.name for p in rig_node.NODE_PARAMETERS if p.name in core and p.name != "test_id"]
    # the node refuses what the core refuses, in the core's words
    with pytest.raises(Exception) as err:
        RigParameters(servo_bandwidth=0.0).validate()
    assert nodeutil.refusal(table["servo_bandwidth"], 0.0) == err.value.allowed == "a finite number > 0 Hz"
    assert nodeutil.refusal(table["servo_bandwidth"], 2000.0) == ""  # the core has no upper bound: neither has the node
    assert nodeutil.refusal(table["coherence"], 1.5) == "0 <= coherence <= 1"
    # a profile-only field keeps its range at set time: speed 0 would refuse every later road test at its start
    with pytest.raises(Exception) as err:
        TestSpec(profile="iso_shaping", speed=0.0).validate()
    assert nodeutil.refusal(table["speed"], 0.0) == err.value.allowed != ""
    assert nodeutil.refusal(table["speed"], 10.0) == ""


def test_no_node_declares_a_range_of_a_core_field_by_hand() -> None:
    from rig_sim.rig.description import RigParameters, TestSpec

    core = {f.name for f in dataclasses.fields(TestSpec)} | {f.name for f in dataclasses.fields(RigParameters)}
    core -= {"test_id", "model"}  # names the suspension / rig nodes use for their own parameters
    hand = []
    for path in sorted((ROOT / "rig_sim" / "nodes").glob("*.py")):
        for n in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Param" and n.args
                    and isinstance(n.args[0], ast.Constant) and n.args[0].value in core):
                hand.append(f"{path.name}:{n.lineno} {n.args[0].value}")
    assert hand == []


def test_rig_parameters_are_parsed_once_and_passed_typed() -> None:
    from rig_sim.rig.description import RigParameters, TestSpec

    spec = TestSpec.from_dict({"parameters": {"taper": 0.05, "actuator": "ideal"}})
    rig = spec.rig()
    assert rig is spec.rig() and rig == RigParameters(taper=0.05, actuator="ideal")
    assert spec.replace(duration=2.0).rig() is rig  # carried along, not parsed again
    copies = [dataclasses.replace(spec, test_id=f"run{i}") for i in range(2)]  # a campaign's per-run copies
    assert copies[0].rig() is copies[1].rig() == rig  # one parse of the same text per process
    typed = TestSpec.from_dict({"rig": RigParameters(stroke_limit=0.2)})
    assert typed.parameters_yaml.strip() == "stroke_limit: 0.2" and typed.rig().stroke_limit == 0.2
    spec.parameters_yaml = "taper: 0.1\n"  # the typed object follows its text
    assert spec.rig().taper == 0.1


# ------------------------------------------------------------------------------------------ the layer contract
def test_the_import_contract_catches_an_arrow_that_runs_up(tmp_path: Path) -> None:
    """A copy of the tree with rig_sim/model/_bad.py importing rig_sim.nodes breaks the layers contract."""
    lint = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(lint).exists():
        pytest.skip("import-linter not installed")
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / ".importlinter", tmp_path / ".importlinter")
    (tmp_path / "rig_sim" / "model" / "_bad.py").write_text("from rig_sim.nodes import qos  # noqa: F401\n")
    env = {"PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin", "PYTHONPATH": str(tmp_path)}
    proc = subprocess.run([lint, "--contract", "layers", "--no-cache"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out
    assert "rig_sim.model is not allowed to import rig_sim.nodes" in out and "rig_sim.model._bad" in out, out
