"""The tables, figures and quoted outputs of README.md and docs/ are what their scripts make today.

Each is a block ``<!-- made by: python scripts/NAME.py ARGS | BLOCK -->`` (scripts/docblocks.py):
the fast scripts run here in CI, the slow ones (the paper's figures, whole experiments) in
the slow suite, so that a number that drifted from the code fails a test.
"""

from __future__ import annotations

import importlib.util
import json
import re
import statistics
import sys
from pathlib import Path

import pytest
from conftest import REPO

_spec = importlib.util.spec_from_file_location("docblocks", REPO / "scripts" / "docblocks.py")
assert _spec is not None and _spec.loader is not None
docblocks = importlib.util.module_from_spec(_spec)
sys.modules["docblocks"] = docblocks
_spec.loader.exec_module(docblocks)

BLOCKS = docblocks.all_blocks()
FAST = sorted({b.command for b in BLOCKS if not b.slow})
SLOW = sorted({b.command for b in BLOCKS if b.slow})
#: A figure in a page is followed (or preceded), within this many lines, by its command.
NEAR = 4


def check_command(command: str, workdir: Path) -> None:
    """Every block of ``command`` holds what the script makes; its figures match docs/."""
    mine = [b for b in BLOCKS if b.command == command]
    made = docblocks.expected_bodies(mine, workdir)
    drifted = [d for b in mine if (d := docblocks.drift(b, made[(b.command, b.name)]))]
    assert not drifted, (
        "blocks that drifted from the code (python scripts/docblocks.py --write):\n"
        + "".join(drifted)
    )
    for fig in docblocks.figures_of(workdir):
        assert docblocks.same_pixels(fig, REPO / "docs" / fig.name), (
            f"docs/{fig.name} is not what `{command}` makes today"
        )


def test_every_block_comment_is_a_block_with_a_script_of_the_repository(tmp_path):
    for page in docblocks.PAGES:
        text = page.read_text(encoding="utf-8")
        opened = text.count("<!-- made by")
        assert opened == len(docblocks.blocks_of(page)), f"{page.name}: a block comment not closed"
    for b in BLOCKS:
        docblocks.argv_of(b.command, tmp_path)  # raises for a command outside scripts/


def test_the_pages_have_blocks_for_the_figures_that_drifted_before():
    """The figures issue 23 found drifted are generated now (README speed, config examples, fig. 5)."""
    where = {(b.page.name, b.name) for b in BLOCKS}
    assert {
        ("README.md", "readme"),
        ("config.md", "minimal"),
        ("config.md", "did_you_mean"),
    } <= where
    assert {("reproduction.md", n) for n in ("table", "claims", "limits", "khip")} <= where


def test_the_fit_page_quotes_its_measured_results_from_blocks():
    """personalisation.md's identifiability and 3-D human results are made by their scripts."""
    where = {(b.page.name, b.command.split()[1], b.name) for b in BLOCKS}
    ident = "scripts/fit_identifiability.py"
    human = "scripts/fit_human_example.py"
    assert {
        ("personalisation.md", ident, "table"),
        ("personalisation.md", ident, "bullets"),
        ("personalisation.md", human, "commands"),
        ("personalisation.md", human, "table"),
        ("personalisation.md", human, "free_runs"),
    } <= where


HEAD = "<!-- made by: python scripts/doc_examples.py | did_you_mean -->"


def test_a_drifted_block_is_found_and_rewritten(tmp_path):
    """The checker itself: a page whose block differs from the script is reported and rewritten."""
    page = tmp_path / "page.md"
    page.write_text(f"before\n{HEAD}\nstale\n<!-- end -->\nafter\n")
    (block,) = docblocks.blocks_of(page)
    made = {"did_you_mean": "fresh text"}
    assert "-stale" in docblocks.drift(block, made["did_you_mean"])
    assert docblocks.rewrite(page, {(block.command, block.name): "fresh text"})
    assert page.read_text() == (f"before\n{HEAD}\nfresh text\n<!-- end -->\nafter\n")
    assert docblocks.drift(docblocks.blocks_of(page)[0], "fresh text") == ""


def test_every_figure_of_the_pages_names_the_command_that_makes_it():
    for page in docblocks.PAGES:
        lines = page.read_text(encoding="utf-8").splitlines()
        for i, line in enumerate(lines):
            for fig in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", line):
                near = "\n".join(lines[max(0, i - NEAR) : i + NEAR + 1])
                assert re.search(r"scripts/\w+\.py|pinfollow \w+|python -m pinfollow", near), (
                    f"{page.name}: {fig} without the command that makes it within {NEAR} lines"
                )


@pytest.mark.parametrize("command", FAST)
def test_fast_blocks_hold_what_the_code_gives(command, tmp_path):
    check_command(command, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("command", SLOW)
def test_slow_blocks_hold_what_the_code_gives(command, tmp_path):
    check_command(command, tmp_path)


#: performance.md's blocks rendered from the JSON its benchmarks saved (issue 23, item 1).
PERFORMANCE_BLOCKS = {
    ("python scripts/bench_startup.py --from docs/bench_startup.json", "startup"),
    ("python scripts/bench_startup.py --from docs/bench_startup_dev.json", "startup_dev"),
    ("python scripts/install_size.py --from docs/install_size.json", "install_size"),
    ("python scripts/bench_leader_cap.py --from docs/bench_leader_cap.json", "leader_cap"),
    ("python scripts/bench_sweep.py --from docs/bench_sweep.json", "sweep"),
    ("python scripts/bench_experiment.py --from docs/bench_experiment.json", "experiment"),
    ("python scripts/bench_cluster.py --from docs/bench_cluster.json", "sweep"),
    ("python scripts/bench_cluster.py --from docs/bench_cluster.json", "first_result"),
    ("python scripts/bench_cluster.py --from docs/bench_cluster_long.json", "sweep"),
}
#: Figures with a unit that performance.md's prose may hold outside its blocks: the targets
#: and the simulated durations (set by the benchmarks, not measured), and matrix sizes.
NOT_MEASURED = {"4×", "6×", "1.0 GB", "168 s", "200 s", "2 ×"}
FIGURE_RE = re.compile(r"\d[\d ,.]*\s?(?:×|%|MB|GB|GiB|kB|µs|ms|s\b|x\b)")


def prose_figures(page: Path) -> set[str]:
    """The figures with a unit of a page outside its blocks, code and inline code."""
    text = page.read_text(encoding="utf-8")
    text = re.sub(r"<!-- made by.*?<!-- end -->", "", text, flags=re.S)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    return {m.group(0).strip() for m in FIGURE_RE.finditer(text)}


def test_performance_and_cluster_pages_show_measurements_only_in_blocks():
    """Start-up, install size, sweeps, the experiment, the cluster: each a block of its JSON,
    which the page names; no measured figure left in the prose of performance.md or cluster.md."""
    page = REPO / "docs" / "performance.md"
    mine = {(b.command, b.name) for b in BLOCKS if b.page == page}
    assert mine >= PERFORMANCE_BLOCKS
    for command, _ in PERFORMANCE_BLOCKS:
        saved = command.split("--from ")[1]
        assert (REPO / saved).is_file(), f"{saved}: the JSON its block is rendered from"
        assert f"--save {saved}" in re.sub(r"\s+", " ", page.read_text()), (
            f"performance.md does not say which command saved {saved}"
        )
    assert prose_figures(page) <= NOT_MEASURED, prose_figures(page) - NOT_MEASURED
    assert prose_figures(REPO / "docs" / "cluster.md") == set()


def render(script: str, saved: dict, tmp_path: Path) -> dict[str, str]:
    """The blocks ``scripts/<script>.py --from`` renders from ``saved`` (a tampered copy)."""
    path = tmp_path / "saved.json"
    path.write_text(json.dumps(saved))
    return docblocks.generate(f"python scripts/{script}.py --from {path}", tmp_path)


def saved_json(name: str) -> dict:
    return json.loads((REPO / "docs" / name).read_text())


def test_the_start_up_targets_are_said_met_only_when_the_ratios_are_within_them(tmp_path):
    saved = saved_json("bench_startup.json")
    base = statistics.median(saved["runs_s"]["baseline"])
    saved["runs_s"]["run"] = [3.9 * base]
    saved["runs_s"]["first run"] = [5.9 * base]
    text = render("bench_startup", saved, tmp_path)["startup"]
    assert "Both targets are met." in text and "not met" not in text
    assert "| **3.90×** | ≤ 4×: met |" in text
    saved["runs_s"]["run"] = [4.1 * base]
    text = render("bench_startup", saved, tmp_path)["startup"]
    assert "≤ 4×: **not met**" in text and "≤ 6×: met" in text
    assert "Both targets are met" not in text
    assert "takes 4.10× the baseline (target ≤ 4×)" in text


def test_the_install_size_target_is_said_met_only_when_the_install_is_within_it(tmp_path):
    saved = saved_json("install_size.json")
    own = sum(v for k, v in saved["sizes"].items() if k in ("pip", "setuptools", "wheel"))
    saved["sizes"] = {"pip": own, "example-robot-data": 999_000_000}
    text = render("install_size", saved, tmp_path)["install_size"]
    assert "**999 MB**" in text and "is met (1 MB under it)" in text
    saved["sizes"]["numpy"] = 2_000_000
    text = render("install_size", saved, tmp_path)["install_size"]
    assert "**1001 MB**" in text and "is **not met** (1 MB over it)" in text


def test_the_cluster_blocks_follow_from_the_timings(tmp_path):
    saved = saved_json("bench_cluster.json")
    saved["sweep"].update(local_s=[4.0, 5.0], cluster_s=[5.0, 6.0], identical=False)
    fresh = {r["label"]: r for r in saved["first_result"]}
    fresh["compiled + warm-up, empty numba cache"].update(first_s=6.0, next_s=[0.4, 0.5])
    fresh["plain NumPy path (PINFOLLOW_NO_JIT=1)"].update(first_s=2.0, next_s=[1.4, 1.5])
    made = render("bench_cluster", saved, tmp_path)
    assert "throughput is 80.0% of the local pool's (the cluster took 1.00 s more)" in made["sweep"]
    assert "**not** byte-identical" in made["sweep"]
    # plain ahead while 2 + (n - 1) 1.4 < 6 + (n - 1) 0.4: n < 5
    assert "fewer than 5 such runs" in made["first_result"]


def test_a_block_says_when_the_load_exceeded_the_cores(tmp_path):
    saved = saved_json("bench_sweep.json")
    cores = saved["machine"]["cores"]
    saved["machine"].update(load_before=cores + 0.5, load_after=0.1)
    assert "The load exceeded the cores" in render("bench_sweep", saved, tmp_path)["sweep"]
    saved["machine"].update(load_before=cores - 0.5, load_after=cores - 0.5)
    text = render("bench_sweep", saved, tmp_path)["sweep"]
    assert "The load exceeded the cores" not in text
    assert f"load average {cores - 0.5:.1f} before and {cores - 0.5:.1f} after" in text


def test_an_experiment_speed_up_beyond_two_jobs_is_said_to_measure_the_load(tmp_path):
    saved = saved_json("bench_experiment.json")
    saved.update(two_jobs_s=[20.0], one_job_s=[36.0])
    text = render("bench_experiment", saved, tmp_path)["experiment"]
    assert "speed-up 1.80x" in text and "more than 2 processes can give" not in text
    saved.update(one_job_s=[60.0])
    text = render("bench_experiment", saved, tmp_path)["experiment"]
    assert "A speed-up of 3.00× with 2 jobs is more than 2 processes can give" in text


#: Figures with a unit that personalisation.md's prose may hold outside its blocks: the
#: recordings' checks and messages, the protocol, the defaults and the synthetic person's
#: settings (not measured).
FIT_NOT_MEASURED = {
    "0.1 %", "0.01 s", "0.02 s", "2 s", "2 ×", "95 %", "1 %", "168 s", "10 %", "0.2 s", "10 s",
}  # fmt: skip


def test_the_fit_page_shows_measurements_only_in_blocks(tmp_path):
    """No measured figure in personalisation.md's prose (its "## Figures" section aside, which
    holds the benchmark's blocks)."""
    text = (REPO / "docs" / "personalisation.md").read_text(encoding="utf-8")
    start = text.index("\n## Figures\n")
    end = text.index("\n## ", start + 1)
    cut = tmp_path / "personalisation.md"
    cut.write_text(text[:start] + text[end:], encoding="utf-8")
    found = prose_figures(cut)
    assert found <= FIT_NOT_MEASURED, found - FIT_NOT_MEASURED


BRIDGE = "python scripts/bench_bridge.py --from docs/bench_bridge.json"


def _speed_section() -> str:
    text = (REPO / "docs" / "bridge.md").read_text(encoding="utf-8")
    return text.split("## Speed (", 1)[1].split("\n## ", 1)[0]


def test_bridge_md_s_measured_figures_are_blocks_of_bench_bridge(tmp_path):
    """Issue 23 item 1: bridge.md's timing, flood and metrics tables come from the saved runs."""
    names = {b.name for b in BLOCKS if b.page.name == "bridge.md" and b.command == BRIDGE}
    assert {"timing", "flood_100hz", "flood_1000hz", "configs"} <= names
    prose = docblocks.BLOCK_RE.sub("", _speed_section())
    assert not [line for line in prose.splitlines() if line.startswith("|")], (
        "a hand-written table in bridge.md's Speed section"
    )
    section = tmp_path / "speed.md"
    section.write_text(prose, encoding="utf-8")
    # the targets (≥ 99 %, p99 ≤ 1 ms, within 10 %) and serve's read budget (20 per 10 ms)
    assert prose_figures(section) <= {"99 %", "1 ms", "10 %", "10 ms"}, prose_figures(section)


def test_the_bridge_verdicts_follow_from_the_saved_figures(tmp_path):
    """Render from a tampered copy of docs/bench_bridge.json: each verdict flips with its figure."""
    saved = saved_json("bench_bridge.json")
    made = render("bench_bridge", saved, tmp_path)
    for run in saved["runs"]:  # every run states its date, load and machine
        text = made["configs" if run["part"] == "configs" else "timing"]
        if run["part"] == "flood":
            text = made[f"flood_{run['rate_hz']:g}hz"]
        assert run["date"] in text
        assert f"load average {run['load_before'][0]:.1f} before" in text
        assert run["machine"]["cpu"] in text
    udp = next(r for r in saved["runs"] if r["part"] == "udp" and r["duration_s"] < 600)
    fig = udp["figures"]
    fig["in_time"], fig["latency_us"]["p99"] = fig["ticks"], 777.0
    timing = render("bench_bridge", saved, tmp_path)["timing"]
    assert (
        "100.00 % of the ticks in time (target ≥ 99 %: met), p99 777 µs (target ≤ 1 000 µs: met)"
        in timing
    )
    fig["in_time"], fig["latency_us"]["p99"] = round(0.985 * fig["ticks"]), 1001.0
    timing = render("bench_bridge", saved, tmp_path)["timing"]
    assert (
        "98.50 % of the ticks in time (target ≥ 99 %: not met), p99 1 001 µs (target ≤ 1 000 µs: not met)"
        in timing
    )

    long = next(r for r in saved["runs"] if r["part"] == "udp" and r["duration_s"] >= 600)
    long["figures"]["drift"]["relative"] = 2e-5
    assert (
        "2.0·10⁻⁵ (target |drift| ≤ 1.0·10⁻⁵ over 600 s: not met)"
        in render("bench_bridge", saved, tmp_path)["timing"]
    )
    long["figures"]["drift"]["relative"] = -3e-8
    assert (
        "−3.0·10⁻⁸ (target |drift| ≤ 1.0·10⁻⁵ over 600 s: met)"
        in render("bench_bridge", saved, tmp_path)["timing"]
    )

    floods = [r for r in saved["runs"] if r["part"] == "flood" and r["rate_hz"] == 1000]
    for r in floods:
        r["figures"]["alone"]["dropped"] = r["figures"]["flood"]["dropped"] = 0
    assert render("bench_bridge", saved, tmp_path)["flood_1000hz"].count(
        "no tick was dropped"
    ) == len(floods)
    floods[0]["figures"]["flood"]["dropped"] = 7777
    block = render("bench_bridge", saved, tmp_path)["flood_1000hz"]
    assert block.count("no tick was dropped") == len(floods) - 1
    assert "7 777 ticks were dropped" in block

    (configs,) = [r for r in saved["runs"] if r["part"] == "configs"]
    exp = configs["figures"][0]
    exp["reached"], exp["worst_relative"] = exp["targets"], 0.012
    assert (
        "within 1.20 % of `pinfollow run` (target: every target reached, within 10 %: met)"
        in (render("bench_bridge", saved, tmp_path)["configs"])
    )
    exp["worst_relative"] = 0.2
    assert (
        "within 20.00 % of `pinfollow run` (target: every target reached, within 10 %: not met)"
        in (render("bench_bridge", saved, tmp_path)["configs"])
    )
    exp["worst_relative"], exp["reached"] = 0.012, exp["targets"] - 1
    assert "within 10 %: not met" in render("bench_bridge", saved, tmp_path)["configs"]


def test_the_fit_benchmark_s_verdicts_follow_from_the_saved_figures(tmp_path):
    """personalisation.md's table, timing and verdicts are blocks of bench_fit's JSON; a
    tampered copy (one person misidentified, one fit too slow) flips the verdicts."""
    where = {(b.page.name, b.command, b.name) for b in BLOCKS}
    command = "python scripts/bench_fit.py --from docs/bench_fit.json"
    assert {("personalisation.md", command, n) for n in ("table", "timing", "verdicts")} <= where
    saved = saved_json("bench_fit.json")
    n = len(saved["rows"])
    text = render("bench_fit", saved, tmp_path)["verdicts"]
    assert f"within 30 % of the truth: {n} of {n}**" in text
    saved["rows"][0]["k_hip_rel_error"] = 0.5
    saved["rows"][1]["seconds"] = 121.0
    saved["rows"][2]["hip_personal"] = 2 * saved["rows"][2]["hip_default"]
    text = render("bench_fit", saved, tmp_path)["verdicts"]
    assert (
        f"within 30 % of the truth: {n - 1} of {n}**" in text and "(largest error 50.0 %)" in text
    )
    assert f"in ≤ 2 minutes on 2 cores: {n - 1} of {n}** (not met;" in text
    assert f"never worse than the default's: {n - 1} of {n}** — not met" in text
