"""serve's and the device's LSL streams, both found by a query a default resolver sends here.

LabRecorder (liblsl 1.17, default settings) asks ``127.0.0.1:16571``; with liblsl's
machine scope only the process that bound last answered, so with serve and a device on
one machine LabRecorder saw the device's stream and not serve's.
"""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import pytest

pytest.importorskip("pylsl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "study"))
from study_helpers import wait_for  # noqa: E402
from test_study_lsl import _query_127  # noqa: E402


@pytest.mark.slow
def test_serve_and_device_streams_both_answer(tmp_path):
    name = f"pf-{uuid.uuid4().hex[:8]}"
    common = ["paper_3link", "--transport", "lsl", "--lsl-name", name, "--quiet"]
    serve = subprocess.Popen(
        [sys.executable, "-m", "pinfollow", "serve", *common, "--duration", "20",
         "--out", str(tmp_path / "serve")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert wait_for(lambda: _query_127(f"{name}-command", 0.5), 15, "serve's stream")
        device = subprocess.Popen(
            [sys.executable, "-m", "pinfollow", "device", *common, "--duration", "10",
             "--out", str(tmp_path / "device")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            # the device binds after serve: serve's stream must still answer
            assert wait_for(lambda: _query_127(f"{name}-measurement", 0.5), 15, "the device's")
            assert _query_127(f"{name}-command", 2.0)
        finally:
            device.terminate()
            device.wait(timeout=20)
    finally:
        serve.terminate()
        serve.wait(timeout=20)
