"""`rssr gateway --simulate` as a separate process: SIGKILL mid-measurement leaves the store
intact (committed samples and records survive, the cut record is marked interrupted on restart);
SIGTERM shuts down cleanly and stores the running measurement as aborted."""

from __future__ import annotations

import signal
import sqlite3
import time
from pathlib import Path

import numpy as np
from gwtest import command_words, done as _done, simulated_gateway

from rssr_gateway.results import Mode, ResultCode, StatusBit
from rssr_gateway.store import RecordStore


def test_sigkill_mid_measurement_loses_nothing_committed(tmp_path: Path) -> None:
    store_path = tmp_path / "records.sqlite3"
    gw = simulated_gateway(store_path, tmp_path)
    try:
        gw.request(command_words(1, Mode.SINGLE, samples=1200))
        first = gw.wait(_done(1))
        assert first["ST_RESULT"] == ResultCode.OK
        gw.request(command_words(2, Mode.SINGLE, samples=60000, timeout=120.0))
        progress = gw.wait(lambda s: s["ST_REQUEST_ECHO"] == 2 and s["ST_ACQ_SAMPLES"] > 600)
    except BaseException:
        gw.proc.kill()
        raise
    assert gw.signal(signal.SIGKILL) == -signal.SIGKILL

    db = sqlite3.connect(store_path)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()
    store = RecordStore(store_path)
    done, cut = store.record(1), store.record(2)
    assert done.state == "done" and done.results[0].code == ResultCode.OK
    assert done.n_samples == first["ST_SAMPLES_USED"] + first["ST_SAMPLES_REJECTED"]
    assert cut.state == "acquiring" and cut.results == []
    assert cut.n_samples >= progress["ST_ACQ_SAMPLES"] > 600  # flushed before they were counted
    cycles = store.samples(2)["cycle"]
    assert np.all(np.diff(cycles) > 0)
    store.close()

    again = simulated_gateway(store_path, tmp_path)
    try:
        restored = again.status()
        assert restored["ST_REQUEST_ECHO"] == 2 and restored["ST_RESULT"] == ResultCode.ABORTED
        assert restored["ST_STATUS"] & StatusBit.ERROR
        again.request(command_words(2, Mode.SINGLE))  # the PLC rewrites its registers
        time.sleep(0.5)
        assert again.status()["ST_SEQ_BEGIN"] == restored["ST_SEQ_BEGIN"]
        again.request(command_words(3, Mode.SINGLE, samples=1200))
        assert again.wait(_done(3))["ST_RESULT"] == ResultCode.OK
    finally:
        assert again.signal(signal.SIGTERM) == 0
    store = RecordStore(store_path)
    assert store.record(2).state == "interrupted"
    assert store.record(2).n_samples == cut.n_samples
    assert [store.record(i).state for i in (1, 3)] == ["done", "done"]
    store.close()


def test_sigterm_stores_the_running_measurement_as_aborted(tmp_path: Path) -> None:
    store_path = tmp_path / "records.sqlite3"
    gw = simulated_gateway(store_path, tmp_path)
    try:
        gw.request(command_words(7, Mode.SINGLE, samples=60000, timeout=120.0))
        gw.wait(lambda s: s["ST_REQUEST_ECHO"] == 7 and s["ST_ACQ_SAMPLES"] > 300)
    except BaseException:
        gw.proc.kill()
        raise
    assert gw.signal(signal.SIGTERM) == 0, gw.log
    assert any(e.get("message") == "gateway stopped" for e in gw.log), gw.log
    store = RecordStore(store_path)
    record = store.record(1)
    assert record.state == "aborted", gw.log and record.results[-1].code == ResultCode.ABORTED
    assert record.n_samples > 300
    store.close()
