"""Screenshots of an exported page in headless Chromium (for docs and tests).

``python -m pinfollow.viz.snapshot RUN_DIR OUT.png [--size 1000x700]`` writes the HTML page
of a run (its final state, animation paused) and renders it to a PNG.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from ..errors import PinfollowError

#: Where Debian installs Chromium; other names are searched on PATH.
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")
#: Flags of a headless, offline, throw-away Chromium. Software GL (swiftshader) is left
#: out on purpose: with it the WebGL canvas comes out blank.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def find_chromium() -> str | None:
    """Path of a Chromium executable, or ``None``."""
    for name in CHROMIUM_CANDIDATES:
        path = name if os.path.isabs(name) and os.access(name, os.X_OK) else shutil.which(name)
        if path:
            return path
    return None


def screenshot(
    page: str | os.PathLike[str],
    png: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (1000, 700),
    virtual_time_ms: int = 5000,
    chromium: str | None = None,
    timeout: float = 30.0,
    attempts: int = 3,
) -> Path:
    """Render an HTML file to a PNG with headless Chromium.

    Headless Chromium now and then never exits after ``--virtual-time-budget`` (three shots
    in twenty here, on a 2-core machine): a browser that has not finished within
    ``timeout`` is killed with all its processes, its screenshot kept if it wrote one, and
    otherwise started again, up to ``attempts`` times.

    Args:
        page: The HTML file.
        png: The image to write.
        size: Window width and height [px].
        virtual_time_ms: Page time Chromium lets pass before the shot (lets three.js draw).
        chromium: The browser executable (default: :func:`find_chromium`).
        timeout: Seconds before a browser is killed.
        attempts: How many browsers to start at most.

    Raises:
        PinfollowError: When no Chromium is found or it writes no image.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise PinfollowError("no Chromium found (on Debian: apt-get install chromium)")
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    failure = ""
    for _ in range(max(1, attempts)):
        png.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory(prefix="pinfollow-chromium-") as profile:
            cmd = [
                exe,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                f"--virtual-time-budget={virtual_time_ms}",
                f"--screenshot={png}",
                Path(page).resolve().as_uri(),
            ]
            code, err = _run_browser(cmd, timeout)
        if png.is_file() and png.stat().st_size > 0:
            return png
        if code is None:
            failure = f"Chromium did not finish within {timeout:.0f} s"
        else:
            tail = err.decode(errors="replace").strip().splitlines()[-3:]
            failure = f"Chromium wrote no screenshot (exit {code}): {' | '.join(tail)}"
    raise PinfollowError(f"{failure} ({max(1, attempts)} attempt(s))")


def dump_dom(
    page: str | os.PathLike[str],
    *,
    virtual_time_ms: int | None = None,
    chromium: str | None = None,
    timeout: float = 60.0,
) -> tuple[str, float]:
    """The DOM of an HTML file after its scripts ran, read back from headless Chromium.

    Args:
        page: The HTML file.
        virtual_time_ms: Page time to let pass first (``None``: dump after the load event).
        chromium: The browser executable (default: :func:`find_chromium`).
        timeout: Seconds before the browser is killed.

    Returns:
        The serialized DOM and the browser's wall-clock time [s] from start to exit.

    Raises:
        PinfollowError: No Chromium, or it did not finish within ``timeout``.
    """
    import time

    exe = chromium or find_chromium()
    if exe is None:
        raise PinfollowError("no Chromium found (on Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="pinfollow-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom"]
        if virtual_time_ms is not None:
            cmd.append(f"--virtual-time-budget={virtual_time_ms}")
        cmd.append(Path(page).resolve().as_uri())
        start = time.perf_counter()
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            out, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise PinfollowError(f"Chromium did not open {page} within {timeout:.0f} s") from None
        elapsed = time.perf_counter() - start
    return out.decode(errors="replace"), elapsed


def _run_browser(cmd: list[str], timeout: float) -> tuple[int | None, bytes]:
    """Run a browser in its own session; kill the whole session after ``timeout`` s.

    Returns:
        The exit status (``None`` when it was killed) and its stderr.
    """
    proc = subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        _, err = proc.communicate(timeout=timeout)
        return proc.returncode, err
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        return None, err


def main(argv: list[str] | None = None) -> int:
    """Command line: export a run's final state and screenshot it."""
    from .playback import export_html

    parser = argparse.ArgumentParser(prog="python -m pinfollow.viz.snapshot", description=__doc__)
    parser.add_argument("run_dir", help="a directory written by 'pinfollow run --out'")
    parser.add_argument("png", help="image to write")
    parser.add_argument("--size", default="1000x700", help="WIDTHxHEIGHT in pixels")
    args = parser.parse_args(argv)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size: expected WIDTHxHEIGHT, got {args.size!r}")
    try:
        with tempfile.TemporaryDirectory(prefix="pinfollow-snapshot-") as tmp:
            page = export_html(args.run_dir, Path(tmp) / "view.html", play=False)
            out = screenshot(page, args.png, size=(width, height))
    except PinfollowError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
