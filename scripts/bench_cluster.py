"""The same sweep on a local pool (--jobs 2) and on a Dask cluster of 2 single-thread workers.

Starts the cluster itself (a scheduler in this process, ``distributed.LocalCluster`` without
workers, and ``dask worker`` processes on 127.0.0.1 with one thread each), then prints:

1. the sweep's wall time locally (``jobs=2``) and through ``scheduler=`` (best of
   ``--repeat`` runs of each, alternated), the cluster's throughput as a fraction of the
   local pool's, and whether the two ``results.csv`` are byte-identical;
2. the time to the first result on a fresh worker (a new worker process, from the moment
   it is connected): with the compiled kernels and the warm-up plugin (numba's cache
   filled, as on a machine that ran pinfollow before), the same with an empty numba cache
   (a new machine), and on the plain NumPy path (``PINFOLLOW_NO_JIT=1``); then the time of
   the next runs on that worker (nothing compiled twice: they take the time of a warm run).

Usage: ``python scripts/bench_cluster.py [--runs 16] [--duration 200] [--repeat 2]``
(``pip install 'pinfollow[cluster]'``).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from distributed import Client, LocalCluster

from pinfollow.batch.cluster import WARM_UP_PLUGIN, WarmUp
from pinfollow.batch.runinputs import pack
from pinfollow.batch.sweep import RunSpec, run_one, run_sweep
from pinfollow.batch.sweep.execute import warm_up

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "paper_3link.yaml"


@contextlib.contextmanager
def cluster_of(workers: int, env: dict[str, str] | None = None) -> Iterator[str]:
    """A scheduler (in this process) and ``workers`` fresh worker processes; its address."""
    cluster = LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None)
    procs = []
    try:
        with tempfile.TemporaryDirectory() as folder:
            for i in range(workers):
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_worker",
                     cluster.scheduler_address, "--nthreads", "1", "--host", "127.0.0.1",
                     "--no-dashboard", "--local-directory", f"{folder}/w{i}"],
                    env={**os.environ, **(env or {})}, cwd=folder, start_new_session=True,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                ))  # fmt: skip
            with Client(cluster) as client:
                client.wait_for_workers(workers, timeout=300)
            yield cluster.scheduler_address
            for proc in procs:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=60)
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        cluster.close()


def grid(runs: int) -> dict[str, list[float]]:
    return {"follower.alpha": [5.0 + 2.5 * i for i in range(runs)]}


def sweep_times(args: argparse.Namespace, out: Path) -> None:
    fixed = {"simulation.duration": args.duration}
    local_s, remote_s = [], []
    with cluster_of(2) as address:
        for i in range(args.repeat):
            t0 = time.perf_counter()
            run_sweep(CONFIG, grid(args.runs), fixed=fixed, jobs=2, out=out / f"local{i}",
                      progress=False)  # fmt: skip
            local_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_sweep(CONFIG, grid(args.runs), fixed=fixed, scheduler=address,
                      out=out / f"cluster{i}", progress=False)  # fmt: skip
            remote_s.append(time.perf_counter() - t0)
    same = all(
        (out / f"cluster{i}" / "results.csv").read_bytes()
        == (out / "local0" / "results.csv").read_bytes()
        for i in range(args.repeat)
    )
    best_local, best_remote = min(local_s), min(remote_s)
    print(f"sweep of {args.runs} runs of paper_3link ({args.duration:g} s simulated each):")
    print(f"  local pool, --jobs 2:           {best_local:6.2f} s  (runs: "
          f"{', '.join(f'{s:.2f}' for s in local_s)})")  # fmt: skip
    print(f"  cluster, 2 single-thread workers: {best_remote:6.2f} s  (runs: "
          f"{', '.join(f'{s:.2f}' for s in remote_s)})")  # fmt: skip
    print(f"  cluster throughput / local pool: {best_local / best_remote:.1%}")
    print(f"  results.csv byte-identical:      {same}")


def first_result(args: argparse.Namespace, label: str, env: dict[str, str], warm: bool) -> None:
    """One fresh worker: connected, (warm-up plugin,) first run, then two more runs."""
    spec = RunSpec(pack({**_config(args.duration)}, str(CONFIG.parent), carry=True))
    with cluster_of(1, env) as address, Client(address) as client:
        t0 = time.perf_counter()
        if warm:
            client.register_plugin(WarmUp(functools.partial(warm_up, spec)), name=WARM_UP_PLUGIN)
        t_warm = time.perf_counter() - t0
        client.submit(run_one, spec, pure=False).result()
        t_first = time.perf_counter() - t0
        later = []
        for _ in range(2):
            t1 = time.perf_counter()
            client.submit(run_one, spec, pure=False).result()
            later.append(time.perf_counter() - t1)
    print(f"  {label:50s} first result {t_first:6.2f} s (warm-up {t_warm:5.2f} s); "
          f"next runs {later[0]:.2f} s, {later[1]:.2f} s")  # fmt: skip


def _config(duration: float) -> dict:
    import yaml

    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["simulation"]["duration"] = duration
    return cfg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--duration", type=float, default=200.0, help="simulated s per run")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sweep_times(args, Path(tmp))
    print("time to the first result on a fresh worker (one run as above), from its connection:")
    first_result(args, "compiled + warm-up, numba cache filled", {}, True)
    for warm in (True, False):
        with tempfile.TemporaryDirectory() as cache:
            label = f"compiled{' + warm-up' if warm else ', no warm-up'}, empty numba cache"
            first_result(args, label, {"NUMBA_CACHE_DIR": cache}, warm)
    first_result(args, "plain NumPy path (PINFOLLOW_NO_JIT=1)", {"PINFOLLOW_NO_JIT": "1"}, False)


if __name__ == "__main__":
    main()
