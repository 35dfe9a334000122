"""YAML from files and the command line: bounded, strict about keys, numbers as a user means them.

The table cases are in ``tests/config/test_bad_inputs.py``; these are the variants: other places YAML is
read (``--set``, ``--grid``, a run folder's ``config.yaml``), what must still work (merge
keys, anchors used for reuse), and that a hostile config cannot make ``check`` allocate.
"""

from __future__ import annotations

import math
import tracemalloc

import pytest
import yaml
from cases import alias_bomb
from conftest import PAPER_3LINK

import pinfollow as pf
from pinfollow.cli import main
from pinfollow.config import apply_overrides, dump_config, read_yaml
from pinfollow.config.safe_yaml import MAX_ALIAS_NODES, load_yaml

BASE = (
    PAPER_3LINK.read_text()
    .replace("../urdf/", str(PAPER_3LINK.parent.parent / "urdf") + "/")
    .replace("name: paper_3link\n", "")
)


@pytest.mark.parametrize(
    "text, value",
    [("1e-3", 0.001), ("1E5", 1e5), ("-2e-3", -0.002), ("+1e3", 1000.0), ("1.5e3", 1500.0),
     (".5e1", 5.0), ("2e+2", 200.0), ("1000e-3", 1.0), ("-.5", -0.5), ("+.25", 0.25)],
)  # fmt: skip
def test_exponents_without_a_dot_are_numbers(text, value):
    assert load_yaml(f"a: {text}") == {"a": value}
    assert load_yaml(f"a: '{text}'") == {"a": text}  # quoted: the string the user wrote
    assert apply_overrides({}, [f"a={text}"]) == {"a": value}


def test_an_exponent_in_a_config_file_and_in_set(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(BASE.replace("alpha: 10.0", "alpha: 2e1").replace("dt: 0.01", "dt: 1E-2"))
    s = pf.load_config(path, ["task.gain=5e-2"])
    assert s.config["follower"]["alpha"] == 20.0 and s.dt == 0.01
    assert s.config["task"]["gain"] == 0.05
    with pytest.raises(
        pf.ConfigError, match="follower.alpha: expected a number, got the string '2e1'"
    ):
        pf.load_config(path, ["follower.alpha='2e1'"])


def test_merge_keys_and_anchors_for_reuse_still_work(tmp_path):
    text = BASE.replace(
        "weights: {hip: 1.0, shoulder: 0.1, elbow: 0.5}",
        "weights: &w {hip: 1.0, shoulder: 0.1, elbow: 0.5}\nbase_follower: &f {alpha: 5.0}",
    ).replace(
        "follower:\n  type: intent-filter\n  alpha: 10.0",
        "follower:\n  <<: *f\n  type: intent-filter\n  alpha: 20.0",
    )
    data = load_yaml(text)
    assert data["follower"] == {"alpha": 20.0, "type": "intent-filter"}  # explicit key wins
    assert data["weights"] == {"hip": 1.0, "shoulder": 0.1, "elbow": 0.5}


def test_aliases_may_add_up_to_the_bound_and_not_beyond():
    # 10 aliases of a list of n values (n + 1 nodes) add 10 (n + 1) nodes to the text
    def text(n: int) -> str:
        return f"a: &a [{', '.join(['1'] * n)}]\nb: [" + ", ".join(["*a"] * 10) + "]\n"

    n_ok = MAX_ALIAS_NODES // 10 - 1
    assert len(load_yaml(text(n_ok))["b"]) == 10
    with pytest.raises(pf.ConfigError, match=r"^b: its aliases .* expand to"):
        load_yaml(text(MAX_ALIAS_NODES // 8))


def test_check_refuses_an_alias_bomb_without_allocating(tmp_path, capsys):
    path = tmp_path / "bomb.yaml"
    path.write_text(BASE + alias_bomb("name"))
    assert len(path.read_bytes()) < 3000  # paper_3link (1.4 kB with its markers) and the bomb
    tracemalloc.start()
    try:
        assert main(["check", str(path)]) == 2
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 20e6  # the bomb expands to 10**9 strings; refusing it takes kilobytes
    assert f"{path}: name: its aliases" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flag_args",
    [
        ["check", str(PAPER_3LINK), "--set"],
        ["sweep", str(PAPER_3LINK), "--out", "unused", "--grid", "follower.alpha=1,2", "--set"],
        ["sweep", str(PAPER_3LINK), "--out", "unused", "--grid"],
    ],
    ids=["check --set", "sweep --set", "sweep --grid"],
)
@pytest.mark.parametrize(
    "value, says",
    [
        ("&a [x,x,x,x,x,x,x,x,x,x]", None),  # a plain anchor is fine
        ("[" * 3000 + "]" * 3000, "nested more than 64 levels deep"),
        ("9" * 400, "an integer literal of 400 digits"),
        ("{a: 1, a: 2}", "duplicate key 'a'"),
    ],
    ids=["anchor", "deep", "huge integer", "duplicate"],
)
def test_command_line_values_have_the_same_bounds(
    flag_args, value, says, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    args = [*flag_args, f"name={value}"]
    if says is None:
        if flag_args[0] == "check":
            assert main(args) == 0
        return
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "name=...: " + says in err and "Traceback" not in err
    assert not (tmp_path / "unused").exists()


def test_a_run_folder_config_reads_back_through_the_same_reader(tmp_path):
    s = pf.load_config(PAPER_3LINK, ["follower.alpha=2e1", "description='a &b *c: d'"])
    path = tmp_path / "config.yaml"
    path.write_text(dump_config(s.config))
    back = read_yaml(path)
    assert back["follower"]["alpha"] == 20.0 and back["description"] == "a &b *c: d"
    assert back == yaml.safe_load(path.read_text())


def test_a_huge_integer_from_python_is_a_config_error():
    with pytest.raises(
        pf.ConfigError,
        match="follower.alpha: expected a finite number, got an integer of about 5001 digits",
    ):
        pf.load_config(PAPER_3LINK, {"follower.alpha": 10**5000})


# YAML 1.1's surprises: (plain text, what the message says to write)
SURPRISES = [
    ("1:30", "write 90 for that number"),
    ("-1:30", "write -90 for that number"),
    ("1:30.5", "write 90.5 for that number"),
    ("190:20:30", "write 685230 for that number"),
    ("010", "octal number 8 in YAML 1.1 (YAML 1.2 reads 10); write 10 (or 8"),
    ("-010", "write -10 (or -8"),
    ("00", "write 0 without it"),
    ("0_10", "write 10 (or 8"),
    ("08", "YAML 1.2 reads it as 8, YAML 1.1 as a string; write 8"),
    ("0o17", "octal number 15 in YAML 1.2 but a string in YAML 1.1; "),
    ("0x1F", "hexadecimal number 31; numbers are written in decimal: write 31"),
    ("-0x1F", "write -31"),
    ("0b101", "binary number 5; numbers are written in decimal: write 5"),
    ("1_000", "write 1000,"),
    ("1__0", "write 10,"),
    ("1_000.5", "write 1000.5,"),
    ("1_000e-3", "write 1000e-3,"),
    ("yes", "the boolean true in YAML 1.1 but a string in YAML 1.2; write true"),
    ("Yes", "write true"),
    ("ON", "write true"),
    ("no", "the boolean false in YAML 1.1"),
    ("Off", "write false"),
]


@pytest.mark.parametrize("text, says", SURPRISES, ids=[t for t, _ in SURPRISES])
def test_yaml_1_1_surprises_are_refused_with_how_to_write_them(text, says):
    with pytest.raises(pf.ConfigError) as info:
        load_yaml(f"task:\n  target_duration: {text}\n", file="c.yaml")
    message = str(info.value)
    assert message.startswith(f"c.yaml: task.target_duration: {text} ") and says in message
    assert f"or quote it ('{text}') for the text" in message or "leading zero, which" in message
    assert message.endswith("(line 2)")
    # quoted, it is the text as written; as a key, it is refused the same way
    assert load_yaml(f"a: '{text}'") == {"a": text}
    with pytest.raises(pf.ConfigError, match="^weights: "):
        load_yaml(f"weights: {{{text}: 1.0}}")


@pytest.mark.parametrize(
    "text, value",
    [("10", 10), ("-2", -2), ("+3", 3), ("0", 0), ("-0", 0), (".5", 0.5), ("-.5", -0.5),
     ("5.", 5.0), ("0.25", 0.25), ("00.5", 0.5), ("1e-3", 0.001), (".inf", math.inf),
     ("true", True), ("False", False), ("y", "y"), ("n", "n"), ("x", "x"), ("hip_01", "hip_01"),
     ("a:b", "a:b"), ("1:3x", "1:3x")],
)  # fmt: skip
def test_what_every_yaml_reads_alike_is_accepted(text, value):
    assert load_yaml(f"a: {text}") == {"a": value}


@pytest.mark.parametrize(
    "replace, key, says",
    [
        ("target_duration: 80.0", "task.target_duration", "1:30 is a base-60 number"),
        ("alpha: 10.0", "follower.alpha", "010 has a leading zero"),
    ],
)
def test_a_config_file_and_set_refuse_the_issue_s_examples(tmp_path, capsys, replace, key, says):
    value = says.split()[0]
    path = tmp_path / "c.yaml"
    path.write_text(BASE.replace(replace, f"{replace.split(':')[0]}: {value}"))
    assert BASE != path.read_text()
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {key}: {says}" in err and "Traceback" not in err
    assert main(["check", str(PAPER_3LINK), "--set", f"{key}={value}"]) == 2
    err = capsys.readouterr().err
    assert f"--set {key}=...: {says}" in err
    assert main(["check", str(PAPER_3LINK), "--set", f"{key}='{value}'"]) == 2
    assert "expected a number, got the string" in capsys.readouterr().err  # quoted: a string
    grid = ["sweep", str(PAPER_3LINK), "--out", str(tmp_path / "no"), "--grid", f"{key}=5,{value}"]
    assert main(grid) == 2
    assert f"--grid {key}=...: {says}" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()


def test_strings_that_look_like_refused_numbers_are_written_quoted_and_read_back(tmp_path):
    texts = [t for t, _ in SURPRISES] + ["1e-3", "-.5", "0o7", "-08", "True", "y"]
    s = pf.load_config(PAPER_3LINK, {"description": texts, "name": "08"})
    dumped = dump_config(s.config)
    back = load_yaml(dumped)
    assert back["description"] == texts and back["name"] == "08"
    assert yaml.safe_load(dumped)["description"] == texts  # any YAML 1.1 reader agrees
