"""Where a campaign's batches fly: in this process, in local worker processes, or on a Dask
cluster. Each sample's row comes back to this process as soon as it is final, so an interrupt
(Ctrl-C, to this process or to its whole process group) loses only the flights still in the air;
stopping takes the workers down with it, within about a second.

A batch is flown by ``run(campaign_json, indices, seeds, progress=None, emit=None)`` (the
campaign's :func:`~mpbft_mj.campaigns.batches.run_batch`); what it reports reaches the caller
as ``on_row(batch, row)``, ``on_progress(batch, vehicle_samples)`` and ``on_done(batch)``.
"""

from __future__ import annotations

import contextlib
import os
import queue as queue_module
import signal
import threading
import time
import uuid
from typing import Any, Callable, Sequence

from ..errors import LinkError, Stopped
from ..interrupts import deferred_interrupt

#: The address this worker process's external flight computer talks to, in a list of one (set per
#: worker process as it starts; None: the campaign file's own ``controller.sil_address``).
SIL_ADDRESS: list[str | None] = [None]

#: how long stopping waits for the workers to hand over the rows they sent, s (then they are killed)
STOP_GRACE_S = 1.0
#: the environment each local worker process starts with, where the user set none of it: one BLAS
#: thread. A worker's linear algebra is small (the scoring's closed-loop poles); OpenBLAS's own
#: threads spin after each call and took the CPU the other worker's flight needed (200 windy
#: landings on 2 workers, three rounds alternated: 13.7, 14.1 and 13.4 s against 13.9, 14.9 and 15.1 s)
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


@contextlib.contextmanager
def worker_environment():
    """:data:`WORKER_ENV` in this process's environment while the workers are started (a spawned
    process inherits it), as it was again after; a variable the user set is left as it is."""
    added = [k for k in WORKER_ENV if k not in os.environ]
    for k in added:
        os.environ[k] = WORKER_ENV[k]
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


class WorkerFailed(RuntimeError):
    """A worker process died or raised what a batch never raises (a bug, or the machine)."""


class _Stop(BaseException):
    """Raised in a worker process by SIGTERM: the campaign is stopping."""


def _stop_on_sigterm(_signum: int, _frame: Any) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: stopping already, the rows sent must get out
    raise _Stop()


def _task_loop(run: Callable, campaign_json: dict, next_task: Callable, put: Callable, progress: bool,
               stop: threading.Event) -> None:
    """Fly the batches ``next_task()`` gives until it gives ``None`` (or ``stop`` is set), telling
    ``put(message)`` of each row, progress, batch done, and a failure (which sets ``stop``)."""
    while not stop.is_set():
        task = next_task()
        if task is None:
            return
        b, indices, seeds = task
        report = (lambda n, b=b: put(("progress", b, n))) if progress else None
        try:
            run(campaign_json, indices, seeds, progress=report, emit=lambda row, b=b: put(("row", b, row)), stop=stop)
        except LinkError as exc:
            put(("link", b, str(exc)))
            stop.set()
            return
        except (_Stop, Stopped):
            stop.set()
            return
        except Exception as exc:  # noqa: BLE001 - a bug: reported to the main process, which stops
            put(("error", b, f"{type(exc).__name__}: {exc}"))
            stop.set()
            return
        put(("done", b, None))


def _worker_main(run: Callable, campaign_json: dict, tasks: "_Tasks", results: Any, address: str | None,
                 progress: bool, threads: int = 1) -> None:
    """A local worker process: fly the batches ``tasks()`` hands out until it hands out ``None``,
    ``threads`` at once. Ctrl-C is the main process's to handle (it started this process with
    SIGINT ignored); SIGTERM stops it (every thread at its next chunk), and the rows it sent before
    are delivered as it exits."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_on_sigterm)
    SIL_ADDRESS[0] = address
    stop = threading.Event()
    extra = [threading.Thread(target=_task_loop, args=(run, campaign_json, tasks, results.put, progress, stop),
                              daemon=True) for _ in range(threads - 1)]
    try:
        for t in extra:
            t.start()
        _task_loop(run, campaign_json, tasks, results.put, progress, stop)
        for t in extra:
            while t.is_alive():
                t.join(0.05)
    except _Stop:
        stop.set()
        for t in extra:
            t.join(2.0)
    finally:
        # exiting: a SIGTERM now (the campaign stopping as this worker finished) must not interrupt
        # the queue's flush of the rows already sent (the main process kills a worker that hangs)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def fly_threads(run: Callable, campaign_json: dict, tasks: Sequence[tuple], *, threads: int, on_row: Callable,
                on_progress: Callable | None, on_done: Callable) -> None:
    """Fly ``tasks`` in this process, ``threads`` batches at once (the callbacks called from this
    thread, in order of arrival). Ctrl-C or a failure stops every thread at its next chunk; every
    row they sent is handed over first."""
    todo: queue_module.Queue = queue_module.Queue()
    for task in tasks:
        todo.put(task)
    messages: queue_module.Queue = queue_module.Queue()
    handle = _Handler(on_row, on_progress or (lambda b, n: None), on_done)
    handle.pending = {t[0] for t in tasks}
    stop = threading.Event()

    def next_task() -> Any:
        try:
            return todo.get_nowait()
        except queue_module.Empty:
            return None

    pool = [threading.Thread(target=_task_loop, args=(run, campaign_json, next_task, messages.put,
                                                      on_progress is not None, stop), daemon=True)
            for _ in range(max(1, threads))]
    try:
        for t in pool:
            t.start()
        while handle.pending:
            try:
                message = messages.get(timeout=0.05)
            except queue_module.Empty:
                if not any(t.is_alive() for t in pool):
                    raise WorkerFailed(f"every thread ended with batches {sorted(handle.pending)} unfinished") from None
                continue
            handle(message)
    finally:
        stop.set()
        for t in pool:
            t.join()
        while True:
            try:
                handle(messages.get_nowait(), rows_only=True)
            except queue_module.Empty:
                break


class _Handler:
    """Dispatches the workers' messages to the caller's callbacks."""

    def __init__(self, on_row: Callable, on_progress: Callable, on_done: Callable) -> None:
        self.on_row, self.on_progress, self.on_done = on_row, on_progress, on_done
        self.pending: set[int] = set()

    def __call__(self, message: tuple, *, rows_only: bool = False) -> None:
        kind, b, payload = message
        if kind == "row":
            self.on_row(b, payload)
        elif rows_only:
            return
        elif kind == "progress":
            self.on_progress(b, payload)
        elif kind == "done":
            self.pending.discard(b)
            self.on_done(b)
        elif kind == "link":
            raise LinkError(payload)
        elif kind == "error":
            raise WorkerFailed(f"a worker failed flying batch {b}: {payload}")


class _Tasks:
    """The batches to fly, handed out in order to whichever worker thread asks next: every worker
    gets the whole list as it starts, and a counter in shared memory says which task is next.

    (They were a multiprocessing queue. Its feeder thread in this process ended only at interpreter
    exit, and its end ran the queue's semaphore finalizers in that thread while the process exited:
    now and then Python's resource tracker then warned on stderr of a "leaked semaphore".)"""

    def __init__(self, tasks: Sequence[tuple], counter: Any) -> None:
        self.tasks, self.counter = list(tasks), counter

    def __call__(self) -> tuple | None:
        with self.counter.get_lock():
            i = self.counter.value
            if i >= len(self.tasks):
                return None
            self.counter.value = i + 1
        return self.tasks[i]


def fly_local(run: Callable, campaign_json: dict, tasks: Sequence[tuple], *, workers: int,
              addresses: Sequence[str] | None, on_row: Callable, on_progress: Callable | None,
              on_done: Callable, threads: int = 1) -> None:
    """Fly ``tasks`` (``(batch, indices, seeds)``) in ``workers`` local processes (spawned, so
    each imports a fresh MuJoCo), worker ``j`` talking to ``addresses[j]`` when there is an
    external flight computer. Returns when every batch is done; on any exception (an interrupt
    included) the workers are stopped first and every row they had sent is handed over."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    todo, results = _Tasks(tasks, ctx.Value("q", 0)), ctx.Queue()
    handle = _Handler(on_row, on_progress or (lambda b, n: None), on_done)
    handle.pending = {t[0] for t in tasks}
    procs = []
    # The workers inherit SIGINT ignored (an ignored signal stays ignored across exec): a Ctrl-C
    # sent to the whole process group is this process's alone to act on, even while a worker is
    # still importing. (A Ctrl-C in the few milliseconds of the forks themselves is ignored.)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with worker_environment():
            for j in range(workers):
                p = ctx.Process(target=_worker_main, daemon=True, name=f"mpbft-worker-{j}",
                                args=(run, campaign_json, todo, results, addresses[j] if addresses else None,
                                      on_progress is not None, max(1, threads)))
                p.start()
                procs.append(p)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        while handle.pending:
            if not _take(results, handle, timeout_s=0.1) and not any(p.is_alive() for p in procs):
                codes = ", ".join(str(p.exitcode) for p in procs)
                raise WorkerFailed(f"every worker process ended (exit codes {codes}) with batches "
                                   f"{sorted(handle.pending)} unfinished")
    finally:
        _stop_local(procs, results, handle)


def _stop_local(procs: list, results: Any, handle: _Handler) -> None:
    """Stop the workers (SIGTERM), taking every row they sent until they have exited; a worker
    still alive after :data:`STOP_GRACE_S` is killed (nothing is read after that, so a message it
    was writing cannot be half-read). Killed also if the taking fails or is interrupted (a second
    Ctrl-C): a worker left alive would hold this process at its exit."""
    for p in procs:
        if p.is_alive():
            p.terminate()
    try:
        deadline = time.monotonic() + STOP_GRACE_S
        while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
            _drain(results, handle, timeout_s=0.02)
        if not any(p.is_alive() for p in procs):
            _drain(results, handle, timeout_s=0.0)
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
            p.join(timeout=1.0)


def _take(results: Any, handle: _Handler, timeout_s: float, *, rows_only: bool = False) -> bool:
    """Hand the workers' next message to ``handle``, waiting up to ``timeout_s`` for it (none:
    ``False``). Ctrl-C is held from the wait until the message is handed over, then raised: an
    interrupt between a message's length and its bytes left the pipe mid-message, and the stop
    that followed read message bytes as a length, then waited for ever for bytes never sent (or
    failed to unpickle them before the workers were killed, and this process waited for them at
    exit). So a Ctrl-C takes effect within ``timeout_s`` plus one message's handling."""
    with deferred_interrupt():
        try:
            message = results.get(timeout=timeout_s) if timeout_s else results.get_nowait()
        except queue_module.Empty:
            return False
        handle(message, rows_only=rows_only)
    return True


def _drain(results: Any, handle: _Handler, timeout_s: float) -> None:
    """Hand over rows (only) until none comes within ``timeout_s`` of the first wait, or at once after."""
    try:
        while _take(results, handle, timeout_s, rows_only=True):
            timeout_s = 0.0
    except (EOFError, OSError):
        return


# -- Dask ---------------------------------------------------------------------------------------


def _dask_batch(run: Callable, campaign_json: dict, b: int, indices: list, seeds: list, queue_name: str,
                stop_name: str) -> str:
    """One batch on a Dask worker: its rows go to the distributed queue ``queue_name`` as they are
    final; the event ``stop_name`` (looked at twice a second) stops it."""
    from distributed import Event, Queue

    rows, stop = Queue(queue_name), Event(stop_name)
    last = [time.monotonic()]

    def progress(_n: int) -> None:  # called every 250 control periods: a look at the stop event
        now = time.monotonic()
        if now - last[0] > 0.5:
            last[0] = now
            if stop.is_set():
                raise _Stop()

    try:
        run(campaign_json, indices, seeds, progress=progress, emit=lambda row: rows.put(("row", b, row)))
    except _Stop:
        return "stopped"
    return "done"


def fly_dask(client: Any, run: Callable, campaign_json: dict, tasks: Sequence[tuple], *, on_row: Callable,
             on_done: Callable) -> None:
    """Fly ``tasks`` on a Dask cluster (``client`` connected): rows come back through a
    distributed queue as they are final; on any exception here the batches are told to stop,
    their rows sent so far are taken, and the futures cancelled."""
    from distributed import Event, Queue, wait

    name = f"mpbft-{os.getpid()}-{uuid.uuid4().hex}"
    rows, stop = Queue(f"{name}-rows", client=client), Event(f"{name}-stop", client=client)
    handle = _Handler(on_row, lambda b, n: None, on_done)
    futures = {client.submit(_dask_batch, run, campaign_json, b, list(idx), list(seeds), f"{name}-rows",
                             f"{name}-stop", pure=False): b for b, idx, seeds in tasks}
    handle.pending = set(futures.values())

    def take_rows() -> None:
        for message in rows.get(batch=True):
            handle(message, rows_only=True)

    try:
        while handle.pending:
            try:
                finished = wait([f for f, b in futures.items() if b in handle.pending], timeout=0.25,
                                return_when="FIRST_COMPLETED").done
            except TimeoutError:
                finished = set()
            take_rows()
            for fut in finished:
                fut.result()  # a batch's exception (LinkError never: external laws do not fly on Dask)
                handle.pending.discard(futures[fut])
                on_done(futures[fut])
    finally:
        if handle.pending:
            stop.set()
            running = [f for f, b in futures.items() if b in handle.pending]
            try:
                wait(running, timeout=STOP_GRACE_S)
            except Exception:  # noqa: BLE001 - not all stopped in time (or the cluster is gone)
                pass
            try:
                take_rows()
            except Exception:  # noqa: BLE001 - a cluster gone: keep what came
                pass
            client.cancel(running)
