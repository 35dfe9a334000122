"""The examples of docs/config.md, run: the minimal config and what ``check`` says of a typo.

Each example is a config file written in a scratch folder beside a link to the
repository's ``urdf/`` (so that the config's ``../urdf/...`` path is the one a reader's
``configs/`` folder would have) and run with ``pinfollow`` as a reader runs it; the blocks
quote the file and what the command printed, word for word.

    python scripts/doc_examples.py [--blocks DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

MINIMAL = """\
model: {urdf: ../urdf/sagittal_arm.urdf}
partition: {leader: [hip, shoulder], follower: [elbow]}
task: {frame: hand, axes: [x, z], gain: 1.0, targets: [[0.5, 0.5]], target_duration: 10.0}
follower: {type: intent-filter, alpha: 40.0}
simulation: {dt: 0.01, initial: {shoulder: -2.75, elbow: 0.52}}
"""

#: The minimal config with one key misspelt.
TYPO = MINIMAL.replace("alpha: 40.0", "alpah: 40.0")


def pinfollow(folder: Path, *args: str) -> tuple[int, str]:
    """Run ``pinfollow ARGS`` in ``folder``; its exit code and what it printed (both streams)."""
    proc = subprocess.run(
        [sys.executable, "-m", "pinfollow", *args],
        cwd=folder,
        capture_output=True,
        text=True,
        check=False,
    )
    return proc.returncode, proc.stdout + proc.stderr


def scratch(root: Path) -> Path:
    """``root/configs`` beside ``root/urdf`` (a link to the repository's models)."""
    (root / "configs").mkdir(parents=True, exist_ok=True)
    link = root / "urdf"
    if not link.exists():
        link.symlink_to(ROOT / "urdf", target_is_directory=True)
    return root / "configs"


def blocks(root: Path) -> dict[str, str]:
    """The blocks of docs/config.md."""
    folder = scratch(root)
    (folder / "minimal.yaml").write_text(MINIMAL)
    (folder / "typo.yaml").write_text(TYPO)
    rc, out = pinfollow(folder, "run", "minimal.yaml", "--no-plot", "--out", "run")
    if rc != 0:
        raise RuntimeError(f"the minimal config failed ({rc}):\n{out}")
    rc_typo, out_typo = pinfollow(folder, "check", "typo.yaml")
    if rc_typo != 2:
        raise RuntimeError(f"check of the typo exited {rc_typo}, not 2:\n{out_typo}")
    return {
        "minimal": "```yaml\n"
        + MINIMAL
        + "```\n\n`pinfollow run minimal.yaml --no-plot --out run` "
        "prints:\n\n```text\n" + out.rstrip("\n") + "\n```",
        "did_you_mean": "`pinfollow check typo.yaml` (the same config with `alpah` for `alpha`) "
        f"exits {rc_typo} and prints:\n\n```text\n" + out_typo.rstrip("\n") + "\n```",
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--blocks", metavar="DIR", help="print the docs' blocks as JSON (scratch in DIR)"
    )
    args = ap.parse_args(argv)
    if args.blocks:
        print(json.dumps(blocks(Path(args.blocks)), ensure_ascii=False, indent=1))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in blocks(Path(tmp)).items():
            print(f"## {name}\n{text}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
