"""Map a campaign's job function over its jobs: serially, on local worker processes or on a Dask cluster.

The job function must be importable by name on every worker (``auv_core.campaign.run_scene``), take
one picklable job and return plain data; results come back in job order whatever the executor, so a
campaign prints and writes the same rows serially, with ``--workers N`` and with ``--cluster ADDRESS``.

Dask distributed is the cluster engine (docs/PERFORMANCE.md says why): an optional extra
(``requirements/cluster.txt``), imported only when ``--cluster`` is given.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The executor options every campaign script shares."""
    ap.add_argument("--workers", type=_worker_arg, default=1, metavar="N",
                    help="local worker processes (0: one per core); each builds its tracker once; "
                         "the rows are identical to the serial run's")
    ap.add_argument("--cluster", metavar="ADDRESS",
                    help="run the jobs on an existing Dask distributed scheduler (e.g. tcp://host:8786; "
                         "its workers need auv_core importable: the same workspace sourced); needs the "
                         "optional extra requirements/cluster.txt")


def _worker_arg(text: str) -> int:
    """``--workers``: an integer ≥ 0, refused by argparse with the flag named otherwise."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0 (0: one per core), got {n}")
    return n


def describe(workers: int, cluster: str | None) -> str:
    if cluster:
        return f"Dask cluster {cluster}"
    n = _worker_count(workers)
    return "serial" if n == 1 else f"{n} worker processes"


def run_jobs(fn: Callable[[Any], Any], jobs: Iterable[Any], *, workers: int = 1,
             cluster: str | None = None, preload: tuple[str, ...] = ()) -> Iterator[Any]:
    """Yield ``fn(job)`` for each job, in job order. ``workers`` 1: in this process; N > 1 (0: one per
    core): a forkserver pool of N processes (``preload``: modules the fork server imports once, so every
    worker starts with them loaded); ``cluster``: a Dask scheduler address (overrides ``workers``)."""
    jobs = list(jobs)
    if workers < 0:
        raise ValueError(f"--workers = {workers}: expected ≥ 0 (0: one per core)")
    if cluster:
        yield from _run_dask(fn, jobs, cluster)
        return
    n = min(_worker_count(workers), max(1, len(jobs)))
    if n == 1:
        yield from map(fn, jobs)
        return
    # forkserver: no fork of this (possibly threaded) process; the server imports ``preload`` once.
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(preload))
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        yield from pool.map(fn, jobs)


def _worker_count(workers: int) -> int:
    return workers if workers > 0 else len(os.sched_getaffinity(0))


def _run_dask(fn: Callable[[Any], Any], jobs: list[Any], address: str) -> Iterator[Any]:
    try:
        from distributed import Client
    except ImportError as exc:
        raise SystemExit(f"--cluster {address}: Dask distributed is not installed "
                         f"(pip install -r requirements/cluster.txt): {exc}") from exc
    try:
        client: Any = Client(address, timeout=30)  # type: ignore[no-untyped-call]
    except (OSError, ValueError, TypeError) as exc:
        raise SystemExit(f"--cluster {address}: no Dask scheduler reachable there: {exc}") from exc
    with client:
        # pure=False: two identical jobs are still two runs (no result sharing by hash).
        futures = client.map(fn, jobs, pure=False)
        try:
            for future in futures:
                yield future.result()
        finally:
            client.cancel(futures)
