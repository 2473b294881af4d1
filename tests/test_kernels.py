"""The kernel choice and the compile notice (kernels.py)."""

from __future__ import annotations

import logging
import threading

import pytest

from elbowsat import kernels


@pytest.fixture
def fresh_notice(monkeypatch):
    """A process that has not announced a compilation yet."""
    monkeypatch.setattr(kernels, "_announced", threading.Event())


def test_a_long_block_says_once_that_it_compiles(fresh_notice, caplog):
    said = threading.Event()

    class Seen(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            said.set()

    logger = logging.getLogger("elbowsat")
    handler = Seen()
    logger.addHandler(handler)
    try:
        with caplog.at_level(logging.INFO, logger="elbowsat"):
            with kernels.compiling(after=0.0):
                assert said.wait(30.0)  # the block lasts until the notice is out: no clock asserted
            with kernels.compiling(after=0.0):
                pass
    finally:
        logger.removeHandler(handler)
    notices = [r.getMessage() for r in caplog.records if r.getMessage() == kernels.COMPILE_NOTICE]
    assert notices == [kernels.COMPILE_NOTICE]  # once per process


def test_a_block_that_ends_in_time_says_nothing(fresh_notice, caplog):
    with caplog.at_level(logging.INFO, logger="elbowsat"), kernels.compiling(after=600.0):
        pass
    assert not [r for r in caplog.records if r.getMessage() == kernels.COMPILE_NOTICE]


def test_the_run_reports_compile_time_apart_from_its_own():
    import elbowsat

    metrics = elbowsat.Scenario.from_dict({"duration": 0.05}).run().metrics()
    assert metrics["compile_time_s"] >= 0.0 and metrics["wall_time_s"] > 0.0
    assert set(metrics) >= {"compile_time_s", "wall_time_s"}
