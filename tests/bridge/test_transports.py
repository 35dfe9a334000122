"""Transports are found by their registry; CONTRIBUTING's recipe of a new one works as written."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIGS, REPO
from test_bridge_processes import _env

import pinfollow.bridge.transports as package
from pinfollow.bridge import protocol as p
from pinfollow.bridge import transport as registry
from pinfollow.bridge.config import layout_of, load_bridge_scenario
from pinfollow.errors import PinfollowError

EXPERIMENT = CONFIGS / "experiment_3link.yaml"


@pytest.fixture
def extra_folder(tmp_path):
    """A folder added to the transports' package, the registry searching again."""
    folder = tmp_path / "more"
    folder.mkdir()
    package.__path__.append(str(folder))
    registry._found = None
    yield folder
    package.__path__.remove(str(folder))
    registry._found = None
    for name in list(sys.modules):
        if name.startswith("pinfollow.bridge.transports.") and name.rsplit(".", 1)[1] in (
            "udp6",
            "again",
        ):
            del sys.modules[name]


def test_the_built_in_transports_are_found_by_their_modules():
    found = registry.transports()
    assert list(found) == ["lsl", "udp"]
    for name, cls in found.items():
        assert cls.__module__ == f"pinfollow.bridge.transports.{name}"
        assert issubclass(cls, registry.Transport) and cls.summary


def test_an_unknown_transport_is_named_with_the_closest_one():
    with pytest.raises(
        PinfollowError, match=r"expected one of lsl, udp, got 'ud'. Did you mean 'udp'"
    ):
        registry.transport("ud")


def test_the_recipe_of_contributing_is_a_working_transport(extra_folder):
    text = (REPO / "CONTRIBUTING.md").read_text()
    section = text.split("## A new transport")[1].split("\n## ")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (extra_folder / "udp6.py").write_text("\n".join(line[3:] for line in code.splitlines()))
    found = registry.transports()
    assert "udp6" in found
    kind = found["udp6"]
    layout = layout_of(load_bridge_scenario(EXPERIMENT, []))
    serve = kind.serve_end({"bind6": "[::1]:0"}, layout)
    host, port = serve.where.rsplit(":", 1)
    assert host == "::1"
    device = kind.device_end({"connect6": f"[::1]:{port}"}, layout, 50.0, False)
    try:
        device.hello(7, 0, 50.0, False)
        got = serve.receive(5.0)
        assert got is not None and isinstance(got[0], p.Hello)
        serve.welcome(got[1], 7, 0, 50.0, 0.25)
        assert isinstance(device.receive(5.0), p.Welcome)
        device.measurement(7, 0, 0, np.zeros(3), None)
        msg, peer = serve.receive(5.0)
        assert isinstance(msg, p.Measurement) and msg.header.session == 7
    finally:
        device.close()
        serve.close()
    with pytest.raises(PinfollowError, match="--connect6: expected serve's port, got 0"):
        kind.device_end({"connect6": "[::1]:0"}, layout, 50.0, False)


def test_two_transports_of_one_name_are_refused(extra_folder):
    (extra_folder / "again.py").write_text(
        "from pinfollow.bridge.transports.udp import UdpTransport\n\n\n"
        "class Again(UdpTransport):\n    name = 'udp'\n"
    )
    with pytest.raises(PinfollowError, match="transport 'udp' is declared twice"):
        registry.transports()


def test_the_command_line_takes_a_transport_s_options_and_refuses_another_s(tmp_path):
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "pinfollow", *args],
            capture_output=True,
            text=True,
            env=_env(),
            timeout=120,
        )

    for args, needle in [
        (["serve", str(EXPERIMENT), "--transport", "lsl", "--bind", ":0"],
         "--bind is for --transport udp, not lsl"),
        (["device", str(EXPERIMENT), "--transport", "lsl", "--connect", ":1"],
         "--connect is for --transport udp, not lsl"),
        (["serve", str(EXPERIMENT), "--transport", "tcp"], "expected one of lsl, udp, got 'tcp'"),
    ]:  # fmt: skip
        res = run(*args)
        assert res.returncode == 2 and needle in res.stderr, res.stderr
        assert "Traceback" not in res.stderr
    helped = run("serve", "--help").stdout
    assert "--bind HOST:PORT" in helped and "--lsl-name NAME" in helped
    assert "--connect" not in helped  # the device's option only
