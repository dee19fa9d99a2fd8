"""Many runs in parallel: :func:`run_many` (seeds of one configuration) over :func:`run_parallel` (any work).

One run of a method is its configuration's ``run(seed, progress)`` (cgpann/methods/).
:func:`run_parallel` spreads picklable work over spawned processes, reporting each
result, error and progress report in this process as it arrives; ``cgpann.evolve`` (via
:func:`run_many`) and ``analysis.study`` both run their seeds through it.

The names this module held before the methods moved into cgpann/methods/ stay importable
from here (cgpann.compat, item 3, says which and why).
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from functools import partial
from typing import Any

from cgpann.methods import MethodConfig, ProgressFn, RunResult

# old import paths (cgpann.compat.OLD_IMPORT_PATHS): the same objects as at their new homes
from cgpann.methods.cgpann import CGPANNConfig as RunConfig
from cgpann.methods.cgpann import run_cgpann as run_evolution
from cgpann.methods.cgpann import run_cgpann_reference as run_evolution_reference
from cgpann.physics import backend_for

__all__ = [
    "RunConfig",
    "RunResult",
    "backend_for",
    "run_evolution",
    "run_evolution_reference",
    "run_many",
    "run_parallel",
]

_progress_queue = None


def _init_worker(queue, parent: int) -> None:
    global _progress_queue
    _progress_queue = queue
    from cgpann.workers import pool_worker

    pool_worker(parent)  # a killed driver leaves no workers behind; Ctrl-C is the parent's


def _queue_progress(seed: int, evaluations: int, best: float) -> None:
    if _progress_queue is not None:
        _progress_queue.put((seed, evaluations, best))


def _in_worker(work: Callable[[Any, ProgressFn | None], Any], item: Any) -> Any:
    return work(item, _queue_progress)


def run_parallel(
    work: Callable[[Any, ProgressFn | None], Any],
    items: Iterable[Any],
    workers: int = 1,
    on_result: Callable[[Any, Any], None] | None = None,
    on_progress: ProgressFn | None = None,
    on_error: Callable[[Any, BaseException], None] | None = None,
    on_quiet: Callable[[int], None] | None = None,
    quiet_seconds: float = 60.0,
) -> list[Any]:
    """``work(item, progress)`` for every item over ``workers`` spawned processes; results in completion order.

    ``work`` must be picklable (a module-level function or a partial of one) when
    workers > 1. ``on_result(item, result)`` is called in this process as each item
    finishes (write it out there, so an interrupted batch keeps every finished one);
    ``on_progress`` gets the progress reports of the workers; ``on_error(item,
    exception)``, when given, is called for an item that raises and the others go on
    (without it the first error propagates); ``on_quiet(pending)`` is called after each
    ``quiet_seconds`` in which no item finished. With one worker (or one item) everything
    runs in this process. On KeyboardInterrupt the pending items are cancelled, the
    workers stopped, and the exception propagates.
    """
    items = list(items)
    results: list[Any] = []
    if workers <= 1 or len(items) <= 1:
        for item in items:
            try:
                r = work(item, on_progress)
            except Exception as err:  # noqa: BLE001 - reported, the other items go on
                if on_error is None:
                    raise
                on_error(item, err)
                continue
            results.append(r)
            if on_result:
                on_result(item, r)
        return results
    return _run_pooled(work, items, workers, on_result, on_progress, on_error, on_quiet, quiet_seconds)


def _run_pooled(work, items, workers, on_result, on_progress, on_error, on_quiet, quiet_seconds) -> list[Any]:
    """run_parallel over a pool of ``workers`` spawned processes."""
    results: list[Any] = []
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(queue, os.getpid())
    )
    try:
        item_of: dict[Future, Any] = {pool.submit(_in_worker, work, item): item for item in items}
        pending: set[Future] = set(item_of)
        last_done = time.monotonic()
        while pending:
            done, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            while not queue.empty():
                report = queue.get_nowait()
                if on_progress:
                    on_progress(*report)
            if done:
                last_done = time.monotonic()
            elif on_quiet is not None and time.monotonic() - last_done >= quiet_seconds:
                on_quiet(len(pending))
                last_done = time.monotonic()
            for fut in done:
                err = fut.exception()
                if err is not None and on_error is not None:
                    on_error(item_of[fut], err)
                    continue
                r = fut.result()
                results.append(r)
                if on_result:
                    on_result(item_of[fut], r)
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # our own workers ignore SIGINT: stop them now rather than after their current run
            p.terminate()
        raise
    pool.shutdown(wait=True)
    return results


def _run_seed(config: MethodConfig, seed: int, progress: ProgressFn | None) -> RunResult:
    return config.run(seed, progress)


def run_many(
    config: MethodConfig,
    seeds: Iterable[int],
    workers: int = 1,
    on_result: Callable[[RunResult], None] | None = None,
    on_progress: ProgressFn | None = None,
    on_error: Callable[[int, BaseException], None] | None = None,
) -> list[RunResult]:
    """One run of ``config``'s method per seed over ``workers`` processes (run_parallel); results in completion order.

    ``on_result(result)`` as each run finishes, ``on_error(seed, exception)`` for a run
    that raises (the others go on; without it the first error propagates).
    """
    return run_parallel(
        partial(_run_seed, config),
        seeds,
        workers,
        on_result=None if on_result is None else (lambda _seed, r: on_result(r)),
        on_progress=on_progress,
        on_error=on_error,
    )
