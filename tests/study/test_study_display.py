"""The pages' server: newest state only, the scene first, checked POSTs, a port in use."""

from __future__ import annotations

import http.client
import json
import socket
import time

import pytest

from pinfollow.errors import PinfollowError
from pinfollow.study.display import Display, parse_display


def _events(port: int, path: str, n: int, pause: float = 0.0, timeout: float = 5.0) -> list:
    """The first ``n`` events of a page's stream, read slowly when ``pause`` > 0."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    conn.request("GET", path)
    resp = conn.getresponse()
    assert resp.status == 200 and resp.getheader("Content-Type") == "text/event-stream"
    out, event = [], None
    while len(out) < n:
        line = resp.fp.readline().decode().rstrip("\n")
        if line.startswith("event: "):
            event = line[7:]
        elif line.startswith("data: "):
            out.append((event, json.loads(line[6:])))
            if pause:
                time.sleep(pause)
    conn.close()
    return out


@pytest.fixture
def display():
    reports, commands = [], []
    d = Display("127.0.0.1", 0, on_report=reports.append,
                on_command=lambda a: commands.append(a) or None)  # fmt: skip
    d.reports, d.commands = reports, commands
    yield d
    d.close()


def test_pages_are_served(display):
    for path, marker in (("/", b"requestAnimationFrame"), ("/operator", b"Repeat block")):
        conn = http.client.HTTPConnection("127.0.0.1", display.port, timeout=5)
        conn.request("GET", path)
        resp = conn.getresponse()
        assert resp.status == 200 and marker in resp.read()
    conn.request("GET", "/nothing")
    assert conn.getresponse().status == 404


def test_the_scene_comes_first_then_the_newest_state(display):
    display.set_scene({"dims": 2})
    display.publish_state({"seq": 0})
    got = _events(display.port, "/events", 2)
    assert got[0] == ("scene", {"dims": 2})
    assert got[1] == ("state", {"seq": 0})


def test_a_stalled_page_skips_states_instead_of_queueing_them(display):
    # a page that stops reading (a frozen tab): the loop's publishing never waits for it,
    # and when the page reads again it gets to the newest state after a few old ones
    # (what the sockets' buffers held), not after every state published meanwhile
    display.set_scene({"dims": 2})
    display.publish_state({"seq": 0, "pad": ""})
    conn = http.client.HTTPConnection("127.0.0.1", display.port, timeout=10)
    conn.request("GET", "/events")
    resp = conn.getresponse()
    assert resp.fp.readline().startswith(b"event: scene")
    assert resp.fp.readline() == b'data: {"dims": 2}\n'
    pad = "x" * 50_000
    published = 2000  # 100 MB: far more than the sockets' buffers hold
    for i in range(1, published + 1):
        display.publish_state({"seq": i, "pad": pad})
    read, seq = 0, -1
    while seq != published:
        line = resp.fp.readline()
        if line.startswith(b"data: "):
            seq = json.loads(line[6:])["seq"]
            read += 1
    conn.close()
    assert read < published / 10, f"{read} states read to reach the newest of {published}"


def _post(port: int, path: str, body: bytes, headers: dict | None = None) -> int:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("POST", path, body, {"Content-Type": "application/json", **(headers or {})})
    return conn.getresponse().status


def test_posts_are_checked(display):
    assert _post(display.port, "/report", b'{"fps": 60}') == 200
    assert display.reports == [{"fps": 60}]
    assert _post(display.port, "/command", b'{"action": "pause"}') == 200
    assert display.commands == ["pause"]
    assert _post(display.port, "/command", b"not json") == 400
    assert _post(display.port, "/command", b"[1, 2]") == 400
    assert _post(display.port, "/report", b"{" + b" " * 70000 + b"}") == 400
    # a page of another site cannot drive the session
    evil = {"Origin": "http://example.org"}
    assert _post(display.port, "/command", b'{"action": "abort"}', evil) == 403
    assert display.commands == ["pause"]


def test_a_port_in_use_is_a_clear_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(
            PinfollowError, match=rf"--display 127.0.0.1:{port}: the port is in use"
        ):
            Display("127.0.0.1", port)


def test_display_addresses():
    assert parse_display("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_display("0") == ("127.0.0.1", 0)
    for bad in ("127.0.0.1:http", "127.0.0.1:70000", ":80"):
        with pytest.raises(PinfollowError, match="--display expects HOST:PORT"):
            parse_display(bad)
