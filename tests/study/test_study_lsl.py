"""LSL on one machine: a default-settings resolver finds every pinfollow stream, nothing else does.

The outlets run in child processes with pinfollow's settings; the resolvers in child
processes with liblsl's defaults (no ``LSLAPICFG``, no ``lsl_api.cfg``), as LabRecorder runs.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
import time
import uuid

import pytest

pytest.importorskip("pylsl")

from study_helpers import wait_for  # noqa: E402

from pinfollow.bridge.lsl_local import MULTICAST_PORT  # noqa: E402

OUTLET = textwrap.dedent(
    """
    import json, os, sys, time
    from pinfollow.study.state_outlet import StateOutlet
    out = StateOutlet(sys.argv[1], ["x", "z"], ["q.hip", "q.shoulder", "q.elbow"],
                      ["HC", "PC", "validation"], 50.0, sys.argv[2])
    # this process's UDP sockets on the port a default resolver queries
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    bound = []
    for line in open("/proc/net/udp").read().splitlines()[1:]:
        cols = line.split()
        if cols[9] in inodes and int(cols[1].split(":")[1], 16) == %d:
            bound.append(cols[1].split(":")[0])
    print(json.dumps({"bound": bound}), flush=True)
    t0 = time.time()
    while time.time() - t0 < float(sys.argv[3]):
        out.push([0.4, 0.6], [0.3, 0.5], [0.0, -2.7, 0.5], "PC", 2, "trial", 1)
        time.sleep(0.02)
    """  # noqa: UP031 (the script holds braces of its own)
    % MULTICAST_PORT
)

RESOLVER = textwrap.dedent(
    """
    import json, sys, pylsl
    found = {}
    for name in sys.argv[1:]:
        infos = pylsl.resolve_byprop("name", name, 1, 5.0)
        if not infos:
            found[name] = None
            continue
        inlet = pylsl.StreamInlet(infos[0])
        info = inlet.info(5.0)
        labels, ch = [], info.desc().child("channels").child("channel")
        while not ch.empty():
            labels.append(ch.child_value("label"))
            ch = ch.next_sibling()
        sample, _ = inlet.pull_sample(timeout=5.0)
        found[name] = {"type": info.type(), "labels": labels, "sample": sample}
    print(json.dumps(found))
    """
)


def _default_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "LSLAPICFG"}
    return env


@pytest.fixture(scope="module")
def two_outlets(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("lsl")
    prefixes = [f"pf-test-{uuid.uuid4().hex[:8]}", f"pf-test-{uuid.uuid4().hex[:8]}"]
    names = [f"{p}-state" for p in prefixes]
    procs = []
    for name in prefixes:
        procs.append(subprocess.Popen(
            [sys.executable, "-c", OUTLET, name, "P01", "30"], stdout=subprocess.PIPE,
            text=True, env=_default_env(), cwd=tmp_path,
        ))  # fmt: skip
        time.sleep(0.3)  # the second binds after the first: the order that hid the first
    bound = [json.loads(p.stdout.readline())["bound"] for p in procs]
    yield names, bound
    for p in procs:
        p.terminate()
        p.wait(timeout=10)


def _query_127(name: str, timeout: float = 2.0) -> list[str]:
    """A stream query as liblsl ≤ 1.17's default resolver sends it to 127.0.0.1:16571.

    Returns the names of the streams that answered.
    """
    recv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    recv.bind(("0.0.0.0", 0))
    port = recv.getsockname()[1]
    qid = str(uuid.uuid4().int % 10**12)
    query = f"session_id='default' and name='{name}'"
    msg = f"LSL:shortinfo\r\n{query}\r\n{port} {qid}\r\n".encode()
    send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    send.sendto(msg, ("127.0.0.1", MULTICAST_PORT))
    recv.settimeout(0.2)
    answers = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            data, _ = recv.recvfrom(65536)
        except TimeoutError:
            continue
        head, _, body = data.decode(errors="replace").partition("\r\n")
        if head == qid and f"<name>{name}</name>" in body:
            answers.append(name)
            break
    recv.close()
    send.close()
    return answers


def test_every_stream_answers_a_query_sent_to_127_0_0_1(two_outlets):
    # the query LabRecorder's resolver (liblsl 1.17) sends on this machine; with liblsl's
    # machine scope only the newest process's responder got it and the first stream hid
    names, bound = two_outlets
    for name in names:
        assert wait_for(lambda n=name: _query_127(n), 10, f"an answer from {name}")


def test_nothing_listens_for_queries_from_other_machines(two_outlets):
    # on the multicast port: the relay's socket on 127.0.0.1 only (none on 0.0.0.0:16571)
    _, bound = two_outlets
    loopback = "0100007F"
    assert all(b == [loopback] or b == [] for b in bound), bound
    assert any(b == [loopback] for b in bound)


def test_a_default_settings_resolver_reads_the_state_stream(two_outlets, tmp_path):
    names, _ = two_outlets
    run = subprocess.run(
        [sys.executable, "-c", RESOLVER, *names], capture_output=True, text=True,
        env=_default_env(), cwd=tmp_path, timeout=60,
    )  # fmt: skip
    found = json.loads(run.stdout)
    for name in names:
        got = found[name]
        assert got is not None, f"{name} not found: {run.stderr[-500:]}"
        assert got["type"] == "pinfollow.state"
        assert got["labels"] == [
            "target.x", "target.z", "x.x", "x.z", "q.hip", "q.shoulder", "q.elbow",
            "condition", "block", "phase", "target_index",
        ]  # fmt: skip
        assert got["sample"] == [0.4, 0.6, 0.3, 0.5, 0.0, -2.7, 0.5, 1.0, 2.0, 2.0, 1.0]
