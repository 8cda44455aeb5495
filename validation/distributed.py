"""Validation cases on Dask (`taichi-rods validate --scheduler local:N | tcp://HOST:PORT`).

One task is one case, run on a worker by the same run_case as in this process into a temporary
folder; its files come back as bytes and the driver writes them into the results folder
atomically as each task completes, so the tables are the bytes an in-process run writes and a
finished case is kept whatever happens to the others. A case is the unit because its runs share
batches whose time step is the smallest member's: splitting one would change its bits. A worker
that dies has its case rerun by the scheduler on another worker (the cluster set up by
taichi_rods.swimmer.scheduler, which also parses --scheduler and imports Dask only when asked).
"""
from __future__ import annotations

import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Callable

from taichi_rods.io.atomic import write_atomic
from taichi_rods_validation.result import CaseResult

_RUN_LOCK = threading.Lock()  # one case at a time per worker process: Taichi's runtime is per process
POLL_S = 0.2


def case_task(name: str, profile: str, threads: int | None, dt_s: float | None = None, integrator: str = "verlet"
              ) -> tuple[CaseResult, dict[str, bytes]]:
    """A Dask task: run one case on this worker; its result and the bytes of every file it wrote."""
    from taichi_rods import runtime
    from taichi_rods_validation.case import run_case
    from taichi_rods_validation.runner import load_case

    with _RUN_LOCK:
        runtime.init("cpu", threads)
        with tempfile.TemporaryDirectory(prefix=f"taichi-rods-{name}-") as tmp:
            result = run_case(load_case(name), profile, Path(tmp), dt_s=dt_s, integrator=integrator)
            files = {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir()) if p.is_file()}
    return result, files


def run_cases_on_dask(scheduler: str, names: list[str], profile: str, out_dir: Path, threads: int | None,
                      say: Callable[[str], None],
                      on_done: Callable[[str, CaseResult | None, BaseException | None], None],
                      dt_s: float | None = None, integrator: str = "verlet") -> None:
    """Run the cases as tasks on the scheduler; on_done(name, result, error) as each completes
    (error: the exception that ended the case, the result then None). Ctrl-C cancels what is
    left and raises KeyboardInterrupt; the cases finished are written already."""
    from taichi_rods.swimmer.scheduler import DaskRunner, interrupts_raise, parse_scheduler, require_dask

    spec = parse_scheduler(scheduler)
    require_dask(spec)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with DaskRunner(spec, threads=threads, say=say) as runner:
        runner.connect()
        client = runner.client
        tag = uuid.uuid4().hex[:8]
        futures = {client.submit(case_task, name, profile, runner.threads, dt_s, integrator, key=f"validate-{name}-{tag}",
                                 pure=False, retries=0): name for name in names}
        pending = set(futures)
        try:
            with interrupts_raise():
                while pending:
                    ready = [f for f in pending if f.done()]
                    for fut in ready:
                        pending.discard(fut)
                        name = futures[fut]
                        try:
                            result, files = fut.result()
                        except Exception as exc:  # the case crashed, or every worker that ran it died
                            fut.release()
                            on_done(name, None, exc)
                            continue
                        fut.release()  # here now: a worker lost later must not take it along to be run again
                        for file_name, data in files.items():
                            write_atomic(out_dir / file_name, lambda fh, data=data: fh.write(data))
                        on_done(name, result, None)
                    if not ready:
                        time.sleep(POLL_S)
        except KeyboardInterrupt:
            for fut in pending:
                fut.cancel()
            raise
