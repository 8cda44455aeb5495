"""Sweeps on Dask: `--scheduler local:N` starts a distributed LocalCluster of N worker processes on
this machine, `--scheduler tcp://HOST:PORT` joins a running cluster. Dask is imported in this
module only, and only once a scheduler is asked for, so the in-process path needs no Dask
(`pip install 'taichi-rods[dask]'` brings it).

- One task is one batch of sweep points, as sweep.split_batches gives them, run on a worker by the
  same sweep.run_in_batches as in this process (the same launch, a design that goes unstable
  dropped and the rest run again in the same way), so the summaries that come back are the same
  bits. The driver keeps each point in the PointStore as its task completes, and the sweep writes
  its files from the store as it does in-process: the same sweep.csv, point for point.
- Workers are processes, one task at a time each (Taichi's runtime is per process); each
  initialises Taichi for its thread count: `--threads`, or for local:N the cores shared out (one
  or two each), or on a joined cluster the worker's own thread count. Should a worker run two
  tasks at once (started with --nthreads > 1), they take turns.
- A worker that dies (killed, out of memory) has its tasks rerun by the scheduler on another
  worker; a batch whose worker died ALLOWED_FAILURES + 1 times is given up (local:N sets this; a
  joined cluster keeps its own `distributed.scheduler.allowed-failures`), and the sweep stops
  with SchedulerError, the points finished being kept. A task that raises (an InputError, say)
  is not retried: it would fail the same way.
- Progress: the workers send the fraction of their batch done as Dask events; the driver reports
  the fraction of all points through the sweep's progress callback, and each batch as it finishes.
- Ctrl-C cancels the futures, keeps every point whose batch had finished, and raises
  sweep.Interrupted; a batch already running stops after its current launch (Dask does not stop
  a running task: the task looks whether it was cancelled between launches). SIGINT stops the
  driver even where it started with SIGINT ignored (a background job of a script), as it stops
  an in-process run (simulator.DeferredInterrupt).
"""
from __future__ import annotations

import contextlib
import importlib.util
import re
import signal
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Callable

from ..runtime.threads import THREADS_PER_CORE, max_threads
from ..errors import InputError, shown

# local:N starts N processes of a few hundred MB each: at most as many as --threads may ask for
MAX_LOCAL_WORKERS = max_threads()
FORMS = (f"local:N (N worker processes on this machine, N an integer in 1..{MAX_LOCAL_WORKERS}, "
         f"{THREADS_PER_CORE} x its cores) or tcp://HOST:PORT (a running Dask scheduler)")
ALLOWED_FAILURES = 2       # local:N gives a batch up when a third worker dies running it (Dask's allowed-failures)
CONNECT_TIMEOUT_S = 10.0   # to reach a tcp:// scheduler
EVENT_EVERY_S = 0.5        # at most this often a worker reports its batch's progress
POLL_S = 0.5               # the driver reports progress at least this often while batches run
CHECK_S = 0.05             # and looks this often for finished batches

_LOCAL = re.compile(r"local:(\d{1,6})")
_TCP = re.compile(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?):(\d{1,6})")


class SchedulerError(RuntimeError):
    """The Dask cluster could not finish the sweep (a batch kept killing its workers, failed on
    one, or the scheduler went away); the points finished are kept."""


@dataclass(frozen=True)
class SchedulerSpec:
    """A parsed --scheduler value: local:N (workers) or tcp://HOST:PORT (address)."""

    text: str
    workers: int | None = None
    address: str | None = None

    @property
    def local(self) -> bool:
        return self.workers is not None


def parse_scheduler(text) -> SchedulerSpec:
    """`local:N` or `tcp://HOST:PORT`; anything else, or Dask not installed, is an InputError
    (raised before anything is started or compiled)."""
    raw = str(text).strip()
    m = _LOCAL.fullmatch(raw)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= MAX_LOCAL_WORKERS:
            raise InputError(f"--scheduler: got {shown(raw)}: N must be an integer in 1..{MAX_LOCAL_WORKERS}; "
                             f"allowed: {FORMS}")
        spec = SchedulerSpec(raw, workers=n)
    else:
        m = _TCP.fullmatch(raw)
        if not m:
            raise InputError(f"--scheduler: got {shown(raw)}; allowed: {FORMS}")
        if not 1 <= int(m.group(2)) <= 65535:
            raise InputError(f"--scheduler: got {shown(raw)}: PORT must be an integer in 1..65535; allowed: {FORMS}")
        spec = SchedulerSpec(raw, address=raw)
    require_dask(spec)
    return spec


def dask_available() -> bool:
    """Whether dask and distributed are installed (found, not imported)."""
    return all(importlib.util.find_spec(name) is not None for name in ("dask", "distributed"))


def _missing(spec_text: str, detail: str = "") -> InputError:
    return InputError(f"--scheduler {spec_text}: needs Dask (the packages dask and distributed), which is not "
                      f"installed here{detail}; install it with: pip install 'taichi-rods[dask]' (or run without "
                      "--scheduler: the batches then run in this process)")


def require_dask(spec: SchedulerSpec) -> None:
    if not dask_available():
        raise _missing(spec.text)


def local_threads(workers: int, threads: int | None) -> int:
    """Taichi threads of each local worker: --threads if given, else the cores shared out among
    the workers, one or two each."""
    from ..runtime.threads import available_cores

    return threads if threads is not None else max(1, min(2, available_cores() // workers))


# -- on a worker ------------------------------------------------------------------------------------
def dask_setup(worker) -> None:
    """Run by each local:N worker as it starts (Dask's preload of this module): Ctrl-C at the
    terminal reaches the workers too, and is the driver's to handle (it cancels the tasks and
    closes the cluster), so the workers ignore it."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


_RUN_LOCK = threading.Lock()  # one batch at a time in a worker process: Taichi's runtime is per process


def _cancelled(worker) -> Callable[[], bool]:
    """Whether the task running in this thread has been cancelled (Ctrl-C at the driver): a
    cancelled task that is already running is not stopped by Dask, so the batch checks this."""
    try:
        from distributed.worker import thread_state

        key = thread_state.key
        tasks = worker.state.tasks
    except (ImportError, AttributeError):
        return lambda: False

    def cancelled() -> bool:
        ts = tasks.get(key)
        return ts is None or getattr(ts, "state", None) in ("cancelled", "released", "forgotten")
    return cancelled


def run_batch_task(designs: list, arch: str, threads: int | None, topic: str, batch: int, measure=None) -> list:
    """A Dask task: one batch of designs run by sweep.run_in_batches exactly as in-process (with
    its `measure`), its progress sent as events under `topic`. Returns the outcomes without their
    runs (summaries).
    Cancelled while it runs, it stops after the current launch (its result is not wanted)."""
    from distributed import get_worker

    from .sweep import run_in_batches

    worker = get_worker()
    if threads is None:
        threads = int(getattr(getattr(worker, "state", worker), "nthreads", 0) or 0) or None
    cancelled = _cancelled(worker)
    last = [0.0]

    def report(fraction: float, text: str) -> None:
        if cancelled():
            raise KeyboardInterrupt  # Simulator.run stops after this launch, as for Ctrl-C
        now = time.monotonic()
        if now - last[0] >= EVENT_EVERY_S:
            last[0] = now
            try:
                worker.log_event(topic, {"batch": batch, "fraction": float(fraction), "text": str(text)})
            except Exception:  # progress is for people: it must not fail a batch
                pass

    with _RUN_LOCK:
        if cancelled():
            return []
        outcomes = run_in_batches(designs, progress=report, arch=arch, threads=threads, measure=measure)
    return [o.summaries_only() for o in outcomes]


# -- on the driver ----------------------------------------------------------------------------------
@contextlib.contextmanager
def interrupts_raise():
    """While the driver waits on its tasks (in the main thread), SIGINT raises KeyboardInterrupt,
    even where the process started with SIGINT ignored, as a job started with & by a
    non-interactive shell does: `kill -INT` must stop the sweep there too, as it stops an
    in-process run. The handler before is restored on leaving."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


class DaskRunner:
    """A Dask client (and, for local:N, its LocalCluster) that runs a sweep's batches as tasks.
    A context manager: it connects (starts the cluster) when there is first something to run,
    and closes what it started on leaving."""

    def __init__(self, spec: SchedulerSpec, *, threads: int | None = None,
                 say: Callable[[str], None] = lambda s: None):
        self.spec, self.say = spec, say
        self.threads = local_threads(spec.workers, threads) if spec.local else threads
        self.client = None
        self.cluster = None
        self.info = {"address": None, "workers": None}

    # -- connecting -----------------------------------------------------------------------------
    def __enter__(self) -> "DaskRunner":
        return self

    def connect(self) -> None:
        if self.client is not None:
            return
        try:
            import distributed
        except ImportError as exc:
            raise _missing(self.spec.text, f" (importing it failed: {exc})") from None
        if self.spec.local:
            import logging

            try:  # (dashboard_address None still takes port 8787 for the scheduler's web server)
                self.cluster = distributed.LocalCluster(
                    n_workers=self.spec.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=":0", silence_logs=logging.CRITICAL, preload=[__name__],
                    scheduler_kwargs={"allowed_failures": ALLOWED_FAILURES})
            except Exception as exc:
                raise SchedulerError(f"--scheduler {self.spec.text}: could not start the workers "
                                     f"({type(exc).__name__}: {exc})") from exc
            try:
                self.client = distributed.Client(self.cluster)
            except BaseException:
                self.cluster.close()
                raise
        else:
            try:
                self.client = distributed.Client(self.spec.address, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"--scheduler {self.spec.text}: cannot reach a Dask scheduler there "
                                 f"({type(exc).__name__}: {exc}); start one (dask scheduler, then dask worker "
                                 f"{self.spec.address} --nthreads 1), or use local:N") from None
        workers = len(self.client.nthreads())
        each = f"{self.threads} Taichi thread(s) each" if self.threads else "Taichi on each worker's own threads"
        self.info = {"address": self.client.scheduler_info().get("address"), "workers": workers}
        self.say(f"Dask: {self.spec.text}, {workers} worker(s), {each}"
                 + ("" if workers else "; waiting for workers to join"))

    def __exit__(self, *exc) -> bool:
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        try:
            if client is not None:
                client.close()
        finally:
            if cluster is not None:
                cluster.close()
        return False

    def describe(self) -> dict:
        """What provenance records of the scheduler (address and workers: None if nothing ran)."""
        return {"scheduler": self.spec.text, **self.info, "taichi_threads_per_worker": self.threads}

    # -- running --------------------------------------------------------------------------------
    def run(self, designs: list, *, progress=None, max_size: int | None = None, step_spread: float | None = None,
            on_batch: Callable | None = None, arch: str = "cpu", measure=None) -> list:
        """Run designs in batches (sweep.split_batches), one task each (run_in_batches with measure
        on the worker), calling on_batch with each
        outcome (indices into `designs`) as its task completes; returns every outcome. Ctrl-C
        cancels the rest and raises sweep.Interrupted; a task's error is raised after cancelling
        the rest (a batch given up for killing its workers as SchedulerError)."""
        from concurrent.futures import CancelledError

        from distributed.scheduler import KilledWorker

        from .sweep import Interrupted, split_batches

        self.connect()
        client = self.client
        groups = split_batches(designs, max_size, step_spread)
        n, total = len(groups), max(1, len(designs))
        topic = f"taichi-rods-sweep-{uuid.uuid4().hex}"
        running: dict[int, tuple[float, str]] = {}   # batch -> (its fraction done, the worker's text)
        lock = threading.Lock()

        def on_event(event) -> None:
            msg = event[1] if isinstance(event, (tuple, list)) and len(event) == 2 else event
            try:
                with lock:
                    running[int(msg["batch"])] = (float(msg["fraction"]), str(msg["text"]))
            except (KeyError, TypeError, ValueError):
                pass

        client.subscribe_topic(topic, on_event)
        futures = {}
        for k, g in enumerate(groups):
            fut = client.submit(run_batch_task, [designs[i] for i in g], arch, self.threads, topic, k, measure,
                                key=f"{topic}-batch-{k + 1}-of-{n}", pure=False, retries=0, priority=n - k)
            futures[fut] = k
        outcomes: list = []
        pending = set(futures)
        done = [0]

        def finish(fut) -> None:
            k = futures[fut]
            try:
                results = fut.result()
            except KilledWorker as exc:
                tries = getattr(exc, "allowed_failures", ALLOWED_FAILURES) + 1
                raise SchedulerError(
                    f"--scheduler {self.spec.text}: batch {k + 1}/{n} ({len(groups[k])} point(s)) was given up: "
                    f"the {tries} workers that ran it died (a crash, or out of memory? the workers' logs say); "
                    "the points finished are kept") from None
            except (CancelledError, OSError) as exc:  # cancelled by the cluster, or the scheduler went away
                raise SchedulerError(f"--scheduler {self.spec.text}: batch {k + 1}/{n} did not come back "
                                     f"({type(exc).__name__}: {exc}); the points finished are kept") from None
            except InputError:  # refused as it would be in this process (run.dt_s above its stable estimate)
                raise
            except Exception as exc:  # e.g. taichi-rods missing on a worker, or no CUDA device there
                raise SchedulerError(f"--scheduler {self.spec.text}: batch {k + 1}/{n} failed on its worker "
                                     f"({type(exc).__name__}: {exc}); the points finished are kept") from exc
            fut.release()  # its result is here now: a worker lost later must not take it along to be run again
            for o in results:
                o = o.summaries_only(groups[k])
                outcomes.append(o)
                if on_batch is not None:
                    on_batch(o)
                if not o.finished and o.unstable is None:
                    raise Interrupted  # a worker interrupted (never in practice)
            done[0] += len(groups[k])
            with lock:
                running.pop(k, None)
            if progress is not None:
                progress(done[0] / total, f"batch {k + 1}/{n}: done")

        # the futures are polled rather than waited on with distributed.wait, which waits through
        # the default client: another client in this process (a notebook's, a test's) would do it
        last = time.monotonic()
        try:
            with interrupts_raise():
                while pending:
                    ready = sorted((f for f in pending if f.done()), key=futures.get)
                    for fut in ready:
                        finish(fut)  # its result may be lost with a worker: then this waits for the rerun
                        pending.discard(fut)
                    if ready:
                        last = time.monotonic()
                        continue
                    time.sleep(CHECK_S)
                    if progress is not None and time.monotonic() - last >= POLL_S:
                        last = time.monotonic()
                        with lock:
                            now = dict(running)
                        if now:
                            part = sum(f * len(groups[k]) for k, (f, _) in now.items())
                            latest = max(now, key=lambda k: now[k][0])
                            names = ", ".join(str(k + 1) for k in sorted(now))
                            progress((done[0] + part) / total, f"batch(es) {names} of {n} running, {now[latest][1]}")
        except KeyboardInterrupt:
            try:  # keep every batch that had finished by now
                for fut in sorted((f for f in pending if f.status == "finished"), key=futures.get):
                    pending.discard(fut)  # (one that Ctrl-C cut short while keeping it is kept again, whole)
                    finish(fut)
            finally:
                client.cancel(list(pending))
            raise Interrupted from None
        except BaseException:
            client.cancel(list(pending))
            raise
        finally:
            try:
                client.unsubscribe_topic(topic)
            except Exception:
                pass
        return outcomes
