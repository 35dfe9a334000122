"""The bad-input table: configs, YAML files, URDFs and measurements that must be refused.

Each case asserts the exact error class and that the message names the culprit (the
file, the dotted key, the joint or the measurement). The same table is in
``docs/safety.md``. Also: XML entity payloads in URDFs, and property tests.
"""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from cases import JOINT, SECRET, alias_bomb, joints, mesh_model
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinfollow as pf
from pinfollow.config import apply_overrides

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "paper_3link.yaml"
BASE = yaml.safe_load(CONFIG.read_text())
Q0 = np.array([0.0, -2.748893571891069, 0.5235987755982988])


def build(overrides: dict):
    cfg = apply_overrides(BASE, overrides)
    return pf.build_scenario(cfg, base_dir=CONFIG.parent, source=CONFIG)


# (id, overrides, error class, substrings the message must contain)
CONFIG_CASES = [
    ("negative alpha", {"follower.alpha": -3}, pf.ConfigError, ["follower.alpha", "positive"]),
    ("alpha not a number", {"follower.alpha": "fast"}, pf.ConfigError, ["follower.alpha", "fast"]),
    ("negative weight", {"weights.elbow": -1.0}, pf.ConfigError, ["weights.elbow", ">= 0"]),
    ("NaN weight", {"weights.elbow": math.nan}, pf.ConfigError, ["weights.elbow", "finite"]),
    (
        "weight too small to solve with",
        {"weights.elbow": 1e-295},
        pf.ConfigError,
        ["weights.elbow", "between 1e-09 and 1e+09"],
    ),
    (
        "too many steps",
        {"simulation.dt": 1e-12},
        pf.ConfigError,
        ["simulation.dt", "at most 1e+07 steps"],
    ),
    ("negative gain", {"posture.gains.hip": -2}, pf.ConfigError, ["posture.gains.hip", ">= 0"]),
    ("zero dt", {"simulation.dt": 0}, pf.ConfigError, ["simulation.dt", "positive"]),
    ("negative dt", {"simulation.dt": -0.01}, pf.ConfigError, ["simulation.dt", "positive"]),
    ("duration < dt", {"simulation.duration": 0.001}, pf.ConfigError, ["simulation.duration"]),
    ("zero task gain", {"task.gain": 0}, pf.ConfigError, ["task.gain", "positive"]),
    (
        "target of the wrong size",
        {"task.targets": [[0.5, 0.5, 0.5]]},
        pf.ConfigError,
        ["task.targets[0]", "expected 2 numbers"],
    ),
    (
        "initial outside the limits",
        {"simulation.initial.elbow": 3.0},
        pf.ConfigError,
        ["simulation.initial.elbow", "[-0.1, 2.6]", "3"],
    ),
    (
        "initial outside overridden limits",
        {"limits.position": {"elbow": [0.0, 0.5]}},
        pf.ConfigError,
        ["simulation.initial.elbow", "[0, 0.5]"],
    ),
    (
        "unknown key",
        {"follower.alpah": 10},
        pf.ConfigError,
        ["follower.alpah", "Did you mean 'alpha'"],
    ),
    ("unknown section", {"limit": {}}, pf.ConfigError, ["limit", "Did you mean 'limits'"]),
    (
        "position limits reversed",
        {"limits.position": {"elbow": [1.0, 0.0]}},
        pf.ConfigError,
        ["limits.position.elbow", "lower <= upper"],
    ),
    (
        "position limits not a pair",
        {"limits.position": {"elbow": 1.0}},
        pf.ConfigError,
        ["limits.position.elbow", "[lower, upper]"],
    ),
    (
        "zero velocity limit",
        {"limits.velocity": {"elbow": 0}},
        pf.ConfigError,
        ["limits.velocity.elbow", "positive"],
    ),
    (
        "limit of an unknown joint",
        {"limits.velocity": {"knee": 1.0}},
        pf.ConfigError,
        ["limits.velocity.knee", "'knee'"],
    ),
    (
        "unknown saturation",
        {"limits.saturation": "squash"},
        pf.ConfigError,
        ["limits.saturation", "redistribute"],
    ),
    ("negative margin", {"limits.margin": -0.1}, pf.ConfigError, ["limits.margin", ">= 0"]),
    ("limits.enabled not a flag", {"limits.enabled": "yes"}, pf.ConfigError, ["limits.enabled"]),
    (
        "negative fault count",
        {"guard.max_consecutive_faults": -1},
        pf.ConfigError,
        ["guard.max_consecutive_faults", "integer >= 0"],
    ),
    (
        "fractional fault count",
        {"guard.max_consecutive_faults": 2.5},
        pf.ConfigError,
        ["guard.max_consecutive_faults"],
    ),
    ("dt factor below 1", {"guard.max_dt_factor": 0.5}, pf.ConfigError, ["guard.max_dt_factor"]),
    (
        "unknown guard key",
        {"guard.max_fault": 3},
        pf.ConfigError,
        ["guard.max_fault", "max_consecutive_faults"],
    ),
    (
        "negative noise",
        {"simulation.measurement": {"noise": -0.1}},
        pf.ConfigError,
        ["simulation.measurement.noise", ">= 0"],
    ),
    (
        "dropout of one",
        {"simulation.measurement": {"dropout": 1.0}},
        pf.ConfigError,
        ["simulation.measurement.dropout", "below 1"],
    ),
    (
        "negative delay",
        {"simulation.measurement": {"delay": -0.01}},
        pf.ConfigError,
        ["simulation.measurement.delay"],
    ),
    (
        "bias of the wrong size",
        {"simulation.measurement": {"bias": [0.1, 0.2, 0.3]}},
        pf.ConfigError,
        ["simulation.measurement.bias", "2 numbers"],
    ),
    (
        "misspelt sensor key",
        {"simulation.measurement": {"nosie": 0.1}},
        pf.ConfigError,
        ["simulation.measurement.nosie", "Did you mean 'noise'"],
    ),
    (
        "unknown follower joint",
        {"partition.follower": ["knee"]},
        pf.ConfigError,
        ["partition.follower", "'knee'"],
    ),
    ("unknown frame", {"task.frame": "hnad"}, pf.ConfigError, ["task.frame", "'hand'"]),
    (
        "unknown follower type",
        {"follower.type": "intent"},
        pf.ConfigError,
        ["follower.type", "intent-filter"],
    ),
    (
        "initial estimate of the wrong size",
        {"follower.initial_estimate": [0.1]},
        pf.ConfigError,
        ["follower.initial_estimate", "2 numbers"],
    ),
    (
        "missing URDF",
        {"model.urdf": "missing.urdf"},
        pf.ConfigError,
        ["model.urdf", "missing.urdf", "not found"],
    ),
]


@pytest.mark.parametrize(
    "overrides, cls, parts", [c[1:] for c in CONFIG_CASES], ids=[c[0] for c in CONFIG_CASES]
)
def test_bad_config(overrides, cls, parts):
    with pytest.raises(pf.PinfollowError) as info:
        build(overrides)
    assert type(info.value) is cls
    message = str(info.value)
    assert str(CONFIG) in message  # the file
    for part in parts:
        assert part in message


YAML_CASES = [
    ("not YAML", "model: [unclosed\n", ["not valid YAML", "line"]),
    ("a list at the top", "- 1\n- 2\n", ["expected a mapping of sections"]),
    ("python object tag", "model: !!python/object/apply:os.system ['true']\n", ["not valid YAML"]),
    (
        "alias bomb in description",
        alias_bomb("description"),
        ["description", "aliases (&anchor / *alias) expand to", "at most 100,000 more"],
    ),
    ("recursive alias", "model: &m {urdf: *m}\n", ["model", "recursive structure"]),
    (
        "duplicate key",
        "follower:\n  alpha: 10\n  type: intent-filter\n  alpha: 40\n",
        ["follower.alpha", "duplicate key 'alpha' on lines 2 and 4"],
    ),
    ("duplicate section", "task: {}\nmodel: {}\ntask: {}\n", ["task", "lines 1 and 3"]),
    (
        "integer of 500 digits",
        "follower:\n  alpha: " + "9" * 500 + "\n",
        ["follower.alpha", "an integer literal of 500 digits", "at most 40"],
    ),
    (
        "integer of 5000 digits",
        "simulation: {dt: " + "1" * 5000 + "}\n",
        ["simulation.dt", "5000 digits"],
    ),
    (
        "number beyond the float range",
        "follower: {alpha: 1e999}\n",
        ["follower.alpha", "beyond the float range", ".inf"],
    ),
    (
        "lists nested 5000 deep",
        "simulation:\n  initial: " + "[" * 5000 + "]" * 5000 + "\n",
        ["simulation.initial[0]", "nested more than 64 levels deep", "line 2"],
    ),
    (
        "mappings nested 3000 deep",
        "a: " + "{b: " * 3000 + "1" + "}" * 3000 + "\n",
        ["a.b.b.b", "nested more than 64 levels deep"],
    ),
    ("a list as a key", "? [a, b]\n: 1\n", ["a key must be a plain name or number"]),
    ("binary file", bytes(range(256)), ["not a text file (byte 128 is not UTF-8)"]),
    ("larger than 4 MiB", "# " + "x" * (4 * 1024 * 1024) + "\n", ["larger than 4 MiB"]),
    (
        "a base-60 number: `target_duration: 1:30`",
        "task:\n  target_duration: 1:30\n",
        ["task.target_duration", "base-60 number in YAML 1.1 (read as 90)", "write 90"],
    ),
    (
        "a leading-zero integer: `alpha: 010`",
        "follower:\n  alpha: 010\n",
        ["follower.alpha", "the octal number 8 in YAML 1.1", "write 10"],
    ),
    (
        "a hexadecimal integer: `seed: 0x1F`",
        "simulation:\n  measurement: {seed: 0x1F}\n",
        ["simulation.measurement.seed", "hexadecimal number 31", "write 31"],
    ),
    (
        "a YAML 1.1 boolean: `enabled: yes`",
        "limits:\n  enabled: yes\n",
        ["limits.enabled", "the boolean true in YAML 1.1 but a string in YAML 1.2", "write true"],
    ),
]


@pytest.mark.parametrize("text, parts", [c[1:] for c in YAML_CASES], ids=[c[0] for c in YAML_CASES])
def test_bad_yaml_file(tmp_path, text, parts):
    path = tmp_path / "bad.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    with pytest.raises(pf.PinfollowError) as info:
        pf.load_config(path)
    assert type(info.value) is pf.ConfigError
    for part in [str(path), *parts]:
        assert part in str(info.value)


URDF_CASES = [
    ("missing file", None, ["nothere.urdf", "not found"]),
    ("not XML", "this is not xml <<", ["not well-formed XML", "line 1"]),
    (
        "revolute without limits",
        '<robot name="r"><link name="a"/><link name="b"/>'
        + JOINT.format(child="b")
        + '<axis xyz="0 0 1"/></joint></robot>',
        ["does not specify limits", "[j]"],
    ),
    (
        "joint to a missing link",
        '<robot name="r"><link name="a"/><link name="b"/>'
        + JOINT.format(child="zz")
        + '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ["joint 'j' (line 1) names the child link 'zz', which the URDF does not declare"],
    ),
    (
        "an isolated link (two roots)",
        '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
        + JOINT.format(child="b")
        + '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ["2 root links (a, c)", "c is in no joint at all"],
    ),
    (
        "a joint 1e300 m from its parent",
        '<robot name="r"><link name="a"/><link name="b"/>'
        + JOINT.format(child="b").replace("<parent", '<origin xyz="1e300 0 0"/><parent')
        + '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
        ["joint 'j' (line 1) lies 1e+300 m from its parent link", "beyond 1000 m"],
    ),
]


URDF_CASES += [
    (
        "joints in a cycle (Pinocchio crashes)",
        joints(("j0", "l2", "l0"), ("j1", "l1", "l0"), ("j2", "l0", "l2")),
        ["the joints 'j0' (l2 -> l0), 'j2' (l0 -> l2) form a cycle", "an ancestor of its parent"],
    ),
    (
        "a cycle of three joints below the root",
        joints(("j0", "r", "a"), ("j1", "a", "b"), ("j2", "b", "c"), ("j3", "c", "a")),
        ["'j1' (a -> b), 'j2' (b -> c), 'j3' (c -> a) form a cycle"],
    ),
    (
        "a joint that is its own parent",
        joints(("j0", "r", "a"), ("j1", "a", "a")),
        ["joint 'j1' has the link 'a' as its own parent and child"],
    ),
    (
        "billion laughs (entities)",
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY l0 "lol">'
        + "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))
        + ']><robot name="&l9;"/>',
        ["document type declaration", "entities are never expanded"],
    ),
    (
        "external entity",
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/hostname">]>'
        '<robot name="&x;"/>',
        ["document type declaration"],
    ),
    ("undeclared entity", '<robot name="&x;"/>', ["not well-formed XML: undefined entity"]),
    (
        "elements nested 10000 deep",
        '<robot name="r">' + "<a>" * 10_000 + "</a>" * 10_000 + "</robot>",
        ["nests elements more than 100 deep"],
    ),
    ("a file of 40 MB", 40 * 1024 * 1024, ["41943040 bytes", "more than 32 MiB is not read"]),
]


@pytest.mark.parametrize("text, parts", [c[1:] for c in URDF_CASES], ids=[c[0] for c in URDF_CASES])
def test_bad_urdf(tmp_path, text, parts):
    path = tmp_path / ("nothere.urdf" if text is None else "bad.urdf")
    if isinstance(text, int):  # a sparse file of that size: nothing to write
        with path.open("wb") as fh:
            fh.truncate(text)
    elif text is not None:
        path.write_text(text)
    with pytest.raises(pf.PinfollowError) as info:
        pf.load_robot(path)
    assert type(info.value) is pf.ModelError
    for part in [path.name, *parts]:
        assert part in str(info.value)


# -- meshes of the visual model -------------------------------------------------------------

MESH_CASES = [
    (
        "package:// climbing out",
        "package://../../outside/secret.obj",
        ["names as its package '..', which is not a package name"],
    ),
    (
        "package:// named '..' from beside the URDF",
        "package://../outside/secret.obj",
        ["names as its package '..', which is not a package name"],
    ),
    ("package:/// with an empty name", "package:///../x.obj", ["'..', which is not a package"]),
    ("package:// with no name", "package:///", ["names as its package an empty name"]),
    ("model:// climbing out", "model://../outside/secret.obj", ["'..', which is not a package"]),
    ("package:// of a dot", "package://./meshes/m.obj", ["'.', which is not a package name"]),
    ("a backslash", "package://pkg\\..\\x/m.obj", ["which is not a package name"]),
    ("%-escaped dots", "package://%2e%2e/outside/secret.obj", ["'%2e%2e', which is not a"]),
    ("a lookalike dot", "package://\u2024\u2024/x.obj", ["which is not a package name"]),
    (
        "a package name, then up out of it",
        "package://pkg/../outside/secret.obj",
        ["outside the model's folders"],
    ),
    ("relative path climbing out", "../../outside/secret.obj", ["outside the model's folders"]),
    ("absolute path elsewhere", "{tmp}/outside/secret.obj", ["outside the model's folders"]),
    ("file:// URL elsewhere", "file://{tmp}/outside/secret.obj", ["outside the model's folders"]),
    (
        "symbolic link out of the package",
        "package://pkg/meshes/link.obj",
        ["leads to {tmp}/outside/secret.obj"],
    ),
    ("a pipe inside the package", "package://pkg/meshes/fifo.obj", ["which is not a regular file"]),
]


@pytest.mark.parametrize("name, parts", [c[1:] for c in MESH_CASES], ids=[c[0] for c in MESH_CASES])
def test_bad_mesh(tmp_path, name, parts):
    path = mesh_model(tmp_path, name.format(tmp=tmp_path))
    pf.load_robot(path)  # the kinematics read no mesh
    with pytest.raises(pf.PinfollowError) as info:
        pf.load_robot(path, with_visuals=True)
    assert type(info.value) is pf.ModelError
    for part in [str(path), "link 'a'", *(p.format(tmp=tmp_path) for p in parts)]:
        assert part in str(info.value)


# -- recordings -----------------------------------------------------------------------------

RECORDED = ROOT / "configs" / "recorded_3link.yaml"
RECORDING_CASES = [
    (
        "a text file",
        f"{SECRET}: not a table\nsecond line\n",
        ["missing t, q.hip (or hip), q.shoulder (or shoulder)"],
    ),
    ("a joint column missing", "t,q.hip\n0,0\n1,0\n", ["missing q.shoulder (or shoulder)"]),
    ("a binary file", bytes(range(256)) * 8, ["a binary file (line 1)"]),
    ("a huge line", "t," + "1" * (2 << 20) + "\n", ["line 1 is longer than 1048576 characters"]),
    (
        "letters among the numbers",
        f"t,hip,shoulder\n0,0,0\n1,{SECRET},0\n",
        ["line 3, column 2: not a number"],
    ),
    (
        "times going back",
        "t,hip,shoulder\n0,0,0\n1,0,0\n0.5,0,0\n",
        ["sample 3 is not after the one before"],
    ),
    ("one sample", "t,hip,shoulder\n0,0,0\n", ["at least two samples"]),
]


@pytest.mark.parametrize(
    "text, parts", [c[1:] for c in RECORDING_CASES], ids=[c[0] for c in RECORDING_CASES]
)
def test_bad_recording(tmp_path, text, parts):
    rec = tmp_path / "rec.csv"
    rec.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(pf.PinfollowError) as info:
        pf.load_config(RECORDED, {"leader.recording": str(rec)})
    assert type(info.value) is pf.ConfigError
    message = str(info.value)
    for part in [str(RECORDED), "leader.recording", str(rec), *parts]:
        assert part in message
    assert SECRET not in message


def strict_guard():
    g = build({"guard.max_consecutive_faults": 0, "guard.range_tolerance": 0.1}).controller
    g.reset()
    g.step(Q0, None, 0.01)
    return g


MEASUREMENT_CASES = [
    ("q NaN", (np.array([np.nan, -2.7, 0.5]), np.zeros(2), 0.01), ["q is not finite"]),
    ("q inf", (np.array([0.0, -np.inf, 0.5]), np.zeros(2), 0.01), ["q is not finite"]),
    ("q out of range", (np.array([0.0, -2.7, 2.9]), np.zeros(2), 0.01), ["out of range", "elbow"]),
    ("q wrong size", (np.zeros(2), np.zeros(2), 0.01), ["q must be 3 numbers"]),
    ("xdot NaN", (Q0, np.array([np.nan, 0.0]), 0.01), ["xdot is not finite"]),
    ("xdot too fast", (Q0, np.array([40.0, 0.0]), 0.01), ["xdot too fast"]),
    ("xdot wrong size", (Q0, np.zeros(3), 0.01), ["xdot must be 2 numbers"]),
    ("xdot dropped", (Q0, None, 0.01), ["dropped sample"]),
    ("dt zero", (Q0, np.zeros(2), 0.0), ["dt = 0.0"]),
    ("dt negative", (Q0, np.zeros(2), -0.01), ["dt = -0.01"]),
    ("dt NaN", (Q0, np.zeros(2), math.nan), ["dt = nan"]),
    ("dt far above nominal", (Q0, np.zeros(2), 1.0), ["dt = 1.0", "nominal 0.01"]),
]


@pytest.mark.parametrize(
    "args, parts", [c[1:] for c in MEASUREMENT_CASES], ids=[c[0] for c in MEASUREMENT_CASES]
)
def test_bad_measurement(args, parts):
    g = strict_guard()
    with pytest.raises(pf.PinfollowError) as info:
        g.step(*args)
    assert type(info.value) is pf.MeasurementError
    for part in parts:
        assert part in str(info.value)


ALL_CASES = [CONFIG_CASES, YAML_CASES, URDF_CASES, MESH_CASES, RECORDING_CASES, MEASUREMENT_CASES]


def test_the_table_has_at_least_30_cases():
    assert sum(len(cases) for cases in ALL_CASES) >= 30


def test_the_docs_table_lists_every_case():
    """docs/safety.md's bad-input table has one row per case, in the same order."""
    text = (ROOT / "docs" / "safety.md").read_text()
    table = re.split(r"\n##+ ", text.split("### The bad-input table", 1)[1], maxsplit=1)[0]
    rows = [line for line in table.splitlines() if re.match(r"^\| \d+ \|", line)]
    cases = [c[0] for cases in ALL_CASES for c in cases]
    assert [int(r.split("|")[1]) for r in rows] == list(range(1, len(rows) + 1))
    assert len(rows) == len(cases)
    for row, case in zip(rows, cases, strict=True):
        assert case in row.split("|")[3], (case, row)


def test_the_docs_rows_of_the_command_line_cite_tests_that_exist():
    """The second table (command line, outputs, processes) names a test in each row."""
    text = (ROOT / "docs" / "safety.md").read_text()
    table = text.split("### Command line, output files and processes", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if re.match(r"^\| \d+ \|", line)]
    first = len([c for cases in ALL_CASES for c in cases]) + 1
    assert [int(r.split("|")[1]) for r in rows] == list(range(first, first + len(rows)))
    for row in rows:
        cited = re.findall(r"`(tests/[\w/]+\.py)?::(test_\w+)`", row.split("|")[5])
        assert cited, row
        module = None
        for file, name in cited:
            module = file or module
            source = (ROOT / module).read_text()
            assert f"def {name}(" in source, (module, name)


# -- XML entity payloads --------------------------------------------------------------------


def xxe_urdf(tmp_path: Path) -> Path:
    secret = tmp_path / "secret.txt"
    secret.write_text(SECRET)
    path = tmp_path / "xxe.urdf"
    path.write_text(
        f'<?xml version="1.0"?>\n<!DOCTYPE robot [ <!ENTITY xxe SYSTEM "file://{secret}"> ]>\n'
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j&xxe;" type="revolute"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>"
    )
    return path


def laughs_urdf(tmp_path: Path) -> Path:
    ents = ['<!ENTITY l0 "lol">'] + [f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10)]
    path = tmp_path / "laughs.urdf"
    path.write_text(
        f'<?xml version="1.0"?>\n<!DOCTYPE robot [ {"".join(ents)} ]>\n'
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j&l9;" type="revolute"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        "</robot>"
    )
    return path


def names_or_error(load, path):
    try:
        return " ".join(load(path))
    except Exception as exc:  # noqa: BLE001 (a refusal is fine; a leak is not)
        return str(exc)


def pinocchio_names(path):
    robot = pf.load_robot(path)
    return [*robot.joint_names, *robot.frame_names]


def yourdfpy_names(path):
    yourdfpy = pytest.importorskip("yourdfpy")
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    return [*urdf.joint_names, *urdf.link_map]


@pytest.mark.parametrize("load", [pinocchio_names, yourdfpy_names], ids=["pinocchio", "yourdfpy"])
def test_external_entities_read_no_file(tmp_path, load):
    text = names_or_error(load, xxe_urdf(tmp_path))
    assert SECRET not in text


@pytest.mark.parametrize("load", [pinocchio_names, yourdfpy_names], ids=["pinocchio", "yourdfpy"])
def test_entity_expansion_does_not_blow_up(tmp_path, load):
    t0 = time.perf_counter()
    text = names_or_error(load, laughs_urdf(tmp_path))
    assert time.perf_counter() - t0 < 5.0
    assert "lollollol" not in text and len(text) < 10_000


def test_lxml_default_parser_does_not_resolve_external_entities(tmp_path):
    etree = pytest.importorskip("lxml.etree")
    try:
        root = etree.parse(str(xxe_urdf(tmp_path))).getroot()
        text = etree.tostring(root).decode()
    except etree.XMLSyntaxError as exc:
        text = str(exc)
    assert SECRET not in text


# -- property tests ---------------------------------------------------------------------------

near_zero = st.sampled_from([0, -0.0, 1e-300, -1e-300, 1e-12, -1e-12, 1e300, math.inf, -math.inf])
odd = st.sampled_from([math.nan, "1", None, True, [], {}, [1.0, 2.0]])
value = st.one_of(near_zero, odd, st.floats(-10, 10, allow_nan=False))
keys = st.sampled_from(
    [
        "follower.alpha",
        "task.gain",
        "simulation.dt",
        "weights.elbow",
        "weights.hip",
        "posture.gains.hip",
        "limits.margin",
        "limits.velocity.elbow",
        "guard.max_dt_factor",
        "guard.range_tolerance",
        "guard.singular_threshold",
        "simulation.initial.elbow",
        "simulation.measurement.noise",
        "simulation.measurement.delay",
        "simulation.damping.threshold",
    ]
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(keys, value, min_size=1, max_size=3))
def test_configs_near_the_boundary_fail_only_with_pinfollow_errors(overrides):
    overrides = {**overrides, "simulation.duration": 0.05}
    try:
        scenario = build(overrides)
        traj = pf.simulate(scenario)
    except pf.PinfollowError:
        return
    # the leader is only observed (huge gains may blow it up); the follower stays finite
    assert np.all(np.isfinite(traj.qdot[:, 2]))


def measurement():
    good_q = st.tuples(st.floats(-1.2, 1.2), st.floats(-3.14, 1.0), st.floats(-0.1, 2.6)).map(
        np.array
    )
    bad_q = st.sampled_from(
        [np.array([np.nan, 0, 0]), np.array([0, 0, np.inf]), np.array([0.0, -2.0, 5.0])]
    )
    good_x = st.tuples(st.floats(-1, 1), st.floats(-1, 1)).map(np.array)
    bad_x = st.sampled_from([None, np.array([np.nan, 0.0]), np.array([1e6, 0.0])])
    dt = st.one_of(st.floats(0.001, 0.05), st.sampled_from([0.0, -0.01, math.nan, 10.0]))
    return st.tuples(st.one_of(good_q, bad_q), st.one_of(good_x, bad_x), dt)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(measurement(), min_size=1, max_size=40), st.sampled_from(["redistribute", "scale"]))
def test_faulty_streams_never_give_a_command_outside_the_limits(stream, strategy):
    over = {
        "guard.max_consecutive_faults": 10_000,
        "guard.range_tolerance": 0.1,
        "limits.saturation": strategy,
    }
    g = build(over).controller
    g.reset()
    lim = g.limits
    for q, xdot, dt in stream:
        u = g.step(q, xdot, dt)
        assert u.shape == (1,) and np.all(np.isfinite(u))
        assert abs(u[0]) <= lim.velocity[0] + 1e-12
        if np.all(np.isfinite(q)) and -0.1 <= q[2] <= 2.6:
            h = max(0.01, dt) if (dt > 0 and dt <= 0.05) else 0.01
            assert -0.1 - 1e-9 <= q[2] + u[0] * h <= 2.6 + 1e-9


def test_absurd_measurement_delay_is_a_config_error():
    """Found by the boundary property test: a delay of 1e300 s overflowed the step count."""
    with pytest.raises(pf.ConfigError) as info:
        pf.load_config(CONFIG, {"simulation.measurement": {"delay": 1e300}})
    assert info.value.key == "simulation.measurement" and "delay" in str(info.value)
