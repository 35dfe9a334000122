"""The JIT policy: what a process imports and when the kernels are compiled.

``import pinfollow`` imports neither numba nor matplotlib; a single ``pinfollow run`` takes
the plain path (no numba) and, with ``--no-plot``, never imports pyplot; ``run --jit``,
sweeps and the Python API compile the kernels when numba is installed; and where numba
has no writable cache folder at all, the kernels are compiled in memory without an error.
Each case runs in a fresh interpreter (what is imported is a property of a process).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import REPO

from pinfollow.fast import kernels

HEAVY = ("numba", "llvmlite", "matplotlib", "yourdfpy", "trimesh", "scipy", "meshcat")


def run_python(code: str, cwd: Path, env: dict | None = None) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON object last."""
    res = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env if env is not None else os.environ.copy(),
        timeout=600,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


REPORT = f"""
import json, sys
from pinfollow.fast import kernels
heavy = sorted(m for m in {HEAVY!r} if m in sys.modules)
print(json.dumps({{"heavy": heavy, "status": kernels.status(), "rc": rc}}))
"""


def test_import_pinfollow_imports_neither_numba_nor_matplotlib(tmp_path):
    got = run_python(
        "import pinfollow, pinfollow.cli, pinfollow.batch.sweep\nrc = 0\n" + REPORT, tmp_path
    )
    assert got["heavy"] == []
    assert got["status"] == "not loaded"


def test_a_single_run_takes_the_plain_path_and_no_plot_no_pyplot(tmp_path):
    code = f"""
        from pinfollow.cli import main
        rc = main(["run", "paper_3link", "--no-plot", "--out", {str(tmp_path / "r")!r},
                   "--set", "simulation.duration=0.5"])
        from pinfollow.fast import kernels
        kernels.use_compiled(False)  # main() put the switch back: show what the run had
    """
    got = run_python(textwrap.dedent(code) + REPORT, tmp_path)
    assert got["rc"] == 0
    assert got["heavy"] == []  # neither numba nor matplotlib
    assert got["status"].startswith("plain NumPy (switched off")
    # and with the plot: matplotlib, still no numba
    code = code.replace('"--no-plot", ', "")
    got = run_python(textwrap.dedent(code) + REPORT, tmp_path)
    assert got["rc"] == 0 and got["heavy"] == ["matplotlib"]
    assert (tmp_path / "r" / "trajectory.png").is_file()


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_run_jit_and_sweeps_compile_the_kernels(tmp_path):
    code = f"""
        from pinfollow.cli import main
        rc = main(["run", "paper_3link", "--no-plot", "--jit", "--out", {str(tmp_path / "r")!r},
                   "--set", "simulation.duration=0.5"])
    """
    got = run_python(textwrap.dedent(code) + REPORT, tmp_path)
    assert got["rc"] == 0 and "numba" in got["heavy"]
    assert got["status"].startswith("compiled (numba")
    code = f"""
        from pinfollow.cli import main
        rc = main(["sweep", "paper_3link", "--grid", "follower.alpha=10", "--jobs", "1",
                   "--set", "simulation.duration=0.5", "--no-progress",
                   "--out", {str(tmp_path / "s")!r}])
    """
    got = run_python(textwrap.dedent(code) + REPORT, tmp_path)
    assert got["rc"] == 0 and got["status"].startswith("compiled (numba")


def test_the_cli_puts_the_switch_back():
    from pinfollow.cli import main

    assert kernels.compiled_wanted()
    assert main(["check", "paper_1d"]) == 0
    assert kernels.compiled_wanted()


def _unwritable_installation(tmp_path: Path) -> tuple[Path, dict]:
    """A copy of the package laid out as a wheel installs it, where nothing can be cached.

    ``pinfollow/fast/__pycache__`` is a file (numba's in-tree cache cannot be made, whoever
    runs the test, root included), ``NUMBA_CACHE_DIR`` and ``HOME`` lie under a file (so
    numba's user-provided and user-wide caches cannot be made either).
    """
    site = tmp_path / "site"
    shutil.copytree(
        REPO / "pinfollow", site / "pinfollow", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(REPO / "configs", site / "pinfollow" / "configs")
    shutil.copytree(REPO / "urdf", site / "pinfollow" / "urdf")
    (site / "pinfollow" / "fast" / "__pycache__").write_text("not a folder")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update(
        PYTHONPATH=str(site),
        PYTHONDONTWRITEBYTECODE="1",
        NUMBA_CACHE_DIR=str(blocker / "numba-cache"),
        HOME=str(blocker / "home"),
    )
    return site, env


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_no_writable_numba_cache_compiles_in_memory_without_an_error(tmp_path):
    site, env = _unwritable_installation(tmp_path)
    code = f"""
        import numpy as np
        import numba
        import pinfollow
        from pinfollow.fast import kernels
        assert pinfollow.__file__.startswith({str(site)!r}), pinfollow.__file__
        # the condition is real: numba cannot cache a function of this package here
        try:
            numba.njit(cache=True)(kernels._PLAIN["smallest_eigenvalue_sym"])
            reproduced = False
        except RuntimeError as exc:
            reproduced = "no locator available" in str(exc)
        assert kernels.enabled()
        A = np.array([[2.0, 1.0], [1.0, 2.0]])
        value = kernels.smallest_eigenvalue_sym(A, 2)
        compiled = isinstance(kernels.smallest_eigenvalue_sym, numba.core.dispatcher.Dispatcher)
        from pinfollow.cli import main
        rc = main(["check", "paper_3link"])
        print(__import__("json").dumps({{"reproduced": reproduced, "value": value,
              "compiled": compiled, "status": kernels.status(), "rc": rc}}))
    """
    got = run_python(code, tmp_path, env)
    assert got["reproduced"], "the test no longer reproduces numba's missing cache"
    assert got["compiled"] and got["value"] == pytest.approx(1.0, abs=1e-12)
    assert "no writable cache" in got["status"]
    assert got["rc"] == 0


def _cache_env(tmp_path: Path, cache: Path) -> dict:
    env = os.environ.copy()
    env.pop("PINFOLLOW_NO_JIT", None)
    env["NUMBA_CACHE_DIR"] = str(cache)
    return env


INDEX_PATHS = """
    import json
    from pinfollow.fast import kernels
    import numba
    paths = [numba.njit(cache=True)(fn)._cache._cache_file._index_path
             for fn in kernels._PLAIN.values()]
    print(json.dumps({"paths": paths}))
"""

#: A compiled run through the Python API and one through the command line.
RUN_COMPILED = """
    import json, warnings
    import pinfollow as pf
    from pinfollow.fast import kernels
    from pinfollow.cli import main
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = pf.simulate(pf.load_config("paper_3link", ["simulation.duration=0.05"]))
    rc = main(["run", "paper_3link", "--jit", "--no-plot", "--out", "out",
               "--set", "simulation.duration=0.05"])
    print(json.dumps({"rows": len(traj), "status": kernels.status(), "rc": rc,
                      "warnings": [str(w.message) for w in caught]}))
"""


@pytest.mark.parametrize("damage", ["garbage", "empty"])
def test_a_damaged_numba_cache_falls_back_to_the_plain_path_with_one_warning(tmp_path, damage):
    """Before: ``UnpicklingError`` / ``EOFError`` from numba in the middle of a run."""
    pytest.importorskip("numba")
    cache = tmp_path / "cache"
    cache.mkdir()
    env = _cache_env(tmp_path, cache)
    paths = [Path(p) for p in run_python(INDEX_PATHS, tmp_path, env)["paths"]]
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"\x80\x04not a pickle at all" if damage == "garbage" else b"")
    got = run_python(RUN_COMPILED, tmp_path, env)
    assert got["rows"] == 6 and got["rc"] == 0
    assert got["status"].startswith("plain NumPy (numba's cache cannot be used")
    shown = [w for w in got["warnings"] if "numba's cache cannot be used" in w]
    assert len(shown) == 1 and str(paths[0].parent) in shown[0], got["warnings"]
    # the plain path's run is the plain run of `pinfollow run` (bit for bit)
    plain = tmp_path / "plain"
    subprocess.run(
        [sys.executable, "-m", "pinfollow", "run", "paper_3link", "--no-plot", "--out", str(plain),
         "--set", "simulation.duration=0.05"],
        cwd=tmp_path, env=env, check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    assert (tmp_path / "out" / "trajectory.csv").read_bytes() == (
        plain / "trajectory.csv"
    ).read_bytes()


def test_a_full_numba_cache_disk_falls_back_to_the_plain_path_with_one_warning(
    small_disk, tmp_path
):
    """Before: ``OSError: [Errno 28] No space left on device`` when numba saved a kernel."""
    pytest.importorskip("numba")
    cache = small_disk / "cache"
    cache.mkdir()
    with contextlib.suppress(OSError), open(small_disk / "filler", "wb") as fh:  # fill the disk
        while True:
            fh.write(b"\0" * 4096)
            fh.flush()
    got = run_python(RUN_COMPILED, tmp_path, _cache_env(tmp_path, cache))
    assert got["rows"] == 6 and got["rc"] == 0
    assert "cannot be written: No space left on device" in got["status"]
    assert len([w for w in got["warnings"] if "numba's cache cannot be used" in w]) == 1
