"""Settings and shared fixtures for the whole suite. The property-based tests explore new random examples when run
by hand and replay one fixed set in CI (`--hypothesis-profile=ci`, passed by
tests/stages/90-pytest.sh), so that a CI verdict depends on the code alone; what a local run
finds becomes an @example in its test. CI also drops hypothesis's per-example deadline: a test
checks behaviour, not wall time, and a loaded CI host is slow without being wrong."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None)


@pytest.fixture
def modbus_encoder_sim(tmp_path: Path) -> Iterator[Callable[..., dict]]:
    """Starts `rssr encoder-sim modbus --port 0 ARGS...` (the virtual Modbus encoders, a
    pymodbus server on 127.0.0.1 in a process of its own) and returns its "ready" line (host,
    port). At teardown the simulator gets SIGTERM and must exit 0; it is killed if it does not."""
    started: list[subprocess.Popen[str]] = []

    def start(*args: str) -> dict:
        sim = subprocess.Popen([sys.executable, "-m", "rssr_tools.cli", "encoder-sim", "modbus",
                                "--port", "0", *args], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
        started.append(sim)
        assert sim.stdout is not None
        return json.loads(sim.stdout.readline())["ready"]

    yield start
    for sim in started:
        try:
            sim.send_signal(signal.SIGTERM)
            assert sim.wait(10) == 0, "the encoder simulator did not stop cleanly on SIGTERM"
        finally:
            if sim.poll() is None:
                sim.kill()
                sim.wait(5)
