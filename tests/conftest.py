"""Shared fixtures: the paper's PDMS tail, small enough for quick tests, and the `fast`
validation suite, run once per session for every test that reads it, beside the other tests."""
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from taichi_rods.model import geometry

WIDTH, THICKNESS, E_PDMS, RHO_PDMS = 100e-6, 10e-6, 1.7e6, 965.0


@pytest.fixture
def tail_props():
    radius, e_rod = geometry.rectangular_beam_to_rod(WIDTH, THICKNESS, E_PDMS)
    return {"radius_m": radius, "youngs_modulus_pa": e_rod, "density_kg_m3": RHO_PDMS,
            "EI": geometry.beam_bending_stiffness(WIDTH, THICKNESS, E_PDMS),
            "rhoA": RHO_PDMS * WIDTH * THICKNESS}


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


_fast_suite: dict = {}  # the `fast` suite's process, started once collection shows a test needs it


@pytest.hookimpl(trylast=True)  # after -k and -m have deselected
def pytest_collection_modifyitems(session, config, items):
    """Start the `fast` validation suite as soon as the collected tests show that one reads it, so
    that it runs beside the other tests (each used about one of 2 cores), on one thread: on two,
    a system split in two parts waits at its barriers whenever the tests hold the other core."""
    if config.option.collectonly or _fast_suite or not any("fast_suite" in item.fixturenames for item in items):
        return
    out = Path(tempfile.mkdtemp(prefix="taichi-rods-fast-suite-"))
    log = open(out / "validate.log", "w")
    command = [sys.executable, "-m", "taichi_rods.cli", "validate", "--profile", "fast", "--threads", "1",
               "--out", str(out / "out")]
    _fast_suite.update(out=out / "out", log=log, process=subprocess.Popen(
        command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL))


def pytest_sessionfinish(session, exitstatus):
    """A session that ends before the suite does (-x, Ctrl-C) stops it (SIGTERM: it keeps what it wrote)."""
    process = _fast_suite.get("process")
    if process is not None and process.poll() is None:
        process.terminate()
        process.wait(timeout=60)
    if _fast_suite:
        _fast_suite["log"].close()  # (already closed where a test read the suite)


@pytest.fixture(scope="session")
def fast_suite():
    """The whole `fast` validation suite, as the README's quick start runs it (`taichi-rods
    validate` in a process of its own, started at collection): (its folder, its exit code, the
    tail of its log). test_validation_cases.py judges it; test_validate_dask.py compares Dask runs
    of two of its cases with it."""
    if not _fast_suite:
        pytest.skip("the fast suite was not started at collection")
    code = _fast_suite["process"].wait()
    _fast_suite["log"].close()
    tail = "\n".join((_fast_suite["out"].parent / "validate.log").read_text().splitlines()[-40:])
    return _fast_suite["out"], code, tail
