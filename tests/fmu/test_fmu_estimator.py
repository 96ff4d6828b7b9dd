"""RSSREstimator in fmpy (FMI 2.0 and 3.0): its outputs equal the Python core's moment estimate
on the same samples to 1e-12, for the whole-history and the sliding-window modes, and its
streaming controls (refresh rate, reset, enable, commanded pose) behave as documented."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import rssr_core as rc
from rssr_tools.fmu_system import FmpyInstance, LogRecord

GEOMETRY = {"l1": 0.1, "l2": 0.1, "l3": 0.2}
POSE = (0.044, 0.108, 0.147, -2.984, 0.029, 0.250)
POSE_NAMES = ("x", "y", "z", "alpha", "beta", "gamma")
REALS = POSE_NAMES + ("sigma_tra", "sigma_rot", "sigma_pos", "k_tra", "k_rot", "k_pos",
                      "residual_rms")
OUTPUTS = REALS + ("samples", "valid", "status")
SIGMA = 2.478e-4
STEP = 1e-3
VERSIONS = [2, 3]


@pytest.fixture(scope="module")
def sweep() -> tuple[np.ndarray, np.ndarray]:
    """Angle pairs as the encoders report them: a whole rocker loop, noise and 8000 steps."""
    s = rc.simulate_sweep(rc.Geometry(**GEOMETRY), rc.Pose.from_params(*POSE), branch="loop",
                          n_step=8000, noise_sigma=1e-4, seed=21, speed=6.0, sample_rate=1000.0)
    return np.asarray(s.theta1, dtype=float), np.asarray(s.theta2, dtype=float)


def estimator(fmu_dir: pathlib.Path, work: pathlib.Path, version: int, parameters: dict,
              log: list[LogRecord] | None = None) -> FmpyInstance:
    e = FmpyInstance(fmu_dir / f"RSSREstimator-fmi{version}.fmu", "estimator", version, work,
                     log=log)
    e.set({**GEOMETRY, "sigma_theta": SIGMA, **parameters})
    e.initialize()
    return e


def feed(e: FmpyInstance, theta1: np.ndarray, theta2: np.ndarray, start: int = 0,
         extra: dict | None = None) -> list[dict[str, float]]:
    """One sample per step; the outputs after each step."""
    rows = []
    for k, (t1, t2) in enumerate(zip(theta1, theta2), start=start):
        e.set({"theta1": float(t1), "theta2": float(t2), **(extra or {})})
        e.step(k * STEP, STEP)
        rows.append(dict(zip(OUTPUTS, e.get(OUTPUTS))))
    return rows


def assert_equals_core(row: dict[str, float], accumulator: rc.MomentAccumulator,
                       **estimate_args) -> None:
    expected = accumulator.estimate(method="taubin", sigma_theta=SIGMA, **estimate_args)
    u = expected.uncertainty
    values = dict(zip(POSE_NAMES, expected.pose.params))
    values.update(sigma_tra=u.sigma_tra, sigma_rot=u.sigma_rot, sigma_pos=u.sigma_pos,
                  k_tra=u.k_tra, k_rot=u.k_rot, k_pos=u.k_pos,
                  residual_rms=expected.residual_rms)
    for name in REALS:
        assert abs(row[name] - values[name]) <= 1e-12 * max(1.0, abs(values[name])), name
    assert row["samples"] == accumulator.count
    assert row["valid"] == 1 and row["status"] == 0


@pytest.mark.parametrize("version", VERSIONS)
def test_whole_history_equals_core(fmu_dir, tmp_path, sweep, version):
    theta1, theta2 = sweep
    e = estimator(fmu_dir, tmp_path, version, {"refresh_rate": 0.0})
    rows = feed(e, theta1, theta2)
    e.close()
    geometry = rc.Geometry(**GEOMETRY)
    for k in (7, 50, 300):
        # Too few samples, a sweep too short, or a short arc without a commanded pose (its
        # guess-free estimate lies 2.7 rad off: declared ambiguous): the core refuses; the FMU
        # reports the same status, not valid, and goes on.
        accumulator = rc.MomentAccumulator(geometry)
        accumulator.add(theta1[:k + 1], theta2[:k + 1])
        with pytest.raises(rc.RssrError) as refused:
            accumulator.estimate(method="taubin", sigma_theta=SIGMA)
        assert rows[k]["status"] == refused.value.status != 0
        assert rows[k]["valid"] == 0 and rows[k]["samples"] == k + 1
    for k in (700, 1000, len(theta1) - 1):
        accumulator = rc.MomentAccumulator(geometry)
        accumulator.add(theta1[:k + 1], theta2[:k + 1])
        assert_equals_core(rows[k], accumulator)
    # The final estimate is near the true pose: a whole loop fixes all six coordinates.
    final = rows[-1]
    assert abs(final["z"] - POSE[2]) < 10 * final["sigma_tra"]


@pytest.mark.parametrize("version", VERSIONS)
def test_sliding_window_equals_core_blocks(fmu_dir, tmp_path, sweep, version):
    theta1, theta2 = sweep
    window = 700
    # A window holds a short arc: started from the commanded pose (guess-free, its estimates
    # would be declared ambiguous).
    commanded = rc.Pose.from_params(*POSE)
    command = {f"{name}_cmd": value for name, value in zip(POSE_NAMES, POSE)}
    e = estimator(fmu_dir, tmp_path, version,
                  {"refresh_rate": 0.0, "window": window, "guess_mode": 2, **command})
    rows = feed(e, theta1, theta2)
    e.close()
    geometry = rc.Geometry(**GEOMETRY)
    block = math.ceil(window / 7)
    for k in (300, 799, 800, 1234, len(theta1) - 1):
        n = k + 1
        # The FMU's ring of 8 blocks: the current (partial or full) block and the 7 before it.
        current_start = ((n - 1) // block) * block
        first = max(0, current_start - 7 * block)
        accumulator = rc.MomentAccumulator(geometry)
        for start in range(first, n, block):
            part = rc.MomentAccumulator(geometry)
            # one sample per add, as the FMU adds them (a block sums 32 at a time, rounded
            # differently: the estimates would agree to 2e-12, not to 1e-12)
            end = min(start + block, n)
            for a, b in zip(theta1[start:end], theta2[start:end]):
                part.add(a, b)
            accumulator.merge(part)
        assert accumulator.count >= min(n, window)
        assert_equals_core(rows[k], accumulator, guess=commanded)


@pytest.mark.parametrize("version", VERSIONS)
def test_refresh_rate_reset_and_enable(fmu_dir, tmp_path, sweep, version):
    theta1, theta2 = sweep
    e = estimator(fmu_dir, tmp_path, version, {"refresh_rate": 20.0})
    rows = feed(e, theta1[:500], theta2[:500])
    samples = np.array([r["samples"] for r in rows])
    # Refreshed at the first step, then every 50 steps (20 Hz at 1 kHz): the estimate holds
    # between refreshes.
    changes = np.flatnonzero(np.diff(samples)) + 1
    assert samples[0] == 1 and list(changes) == list(range(50, 500, 50))
    assert samples[-1] == 451
    # enable = false: samples are not added (the refresh due at the first of these steps still
    # takes in the 49 samples that arrived since the last one).
    rows = feed(e, theta1[500:600], theta2[500:600], start=500, extra={"enable": False})
    assert rows[0]["samples"] == rows[-1]["samples"] == 500
    # reset: emptied, invalid until 9 new samples arrived and a refresh ran.
    rows = feed(e, theta1[600:601], theta2[600:601], start=600, extra={"reset": True,
                                                                       "enable": True})
    assert rows[-1]["samples"] == 0 and rows[-1]["valid"] == 0 and rows[-1]["status"] == 8
    rows = feed(e, theta1[601:1300], theta2[601:1300], start=601, extra={"reset": False})
    assert rows[0]["samples"] == 1 and rows[0]["valid"] == 0
    assert rows[-1]["valid"] == 1 and rows[-1]["samples"] == 651  # refreshed at step 1251
    e.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_commanded_pose_chooses_the_mirror_candidate(fmu_dir, tmp_path, sweep, version):
    theta1, theta2 = sweep
    geometry = rc.Geometry(**GEOMETRY)
    accumulator = rc.MomentAccumulator(geometry)
    accumulator.add(theta1, theta2)
    mirror = accumulator.estimate(method="taubin", sigma_theta=SIGMA).mirror
    command = dict(zip((f"{n}_cmd" for n in POSE_NAMES), mirror.params))
    e = FmpyInstance(fmu_dir / f"RSSREstimator-fmi{version}.fmu", "estimator", version, tmp_path)
    e.set({**GEOMETRY, "sigma_theta": SIGMA, "refresh_rate": 0.0, "guess_mode": 2, **command})
    e.initialize()
    rows = feed(e, theta1, theta2)
    e.close()
    assert_equals_core(rows[-1], accumulator, guess=mirror)
    assert abs(rows[-1]["z"] - mirror.params[2]) < 1e-6  # the commanded side won


@pytest.mark.parametrize("version", VERSIONS)
def test_invalid_parameters_and_inputs(fmu_dir, tmp_path, version):
    log: list[LogRecord] = []
    e = FmpyInstance(fmu_dir / f"RSSREstimator-fmi{version}.fmu", "estimator", version,
                     tmp_path, log=log)
    with pytest.raises(FMICallException) as info:
        e.set({"method": 0})  # Sampson is not a moment method
    assert info.value.status == 3
    assert any("method = 0 refused" in m for _, _, m in log)
    e.fmu.freeInstance()
    e = FmpyInstance(fmu_dir / f"RSSREstimator-fmi{version}.fmu", "estimator", version,
                     tmp_path, log=log)
    e.set({"half_space": 0})
    with pytest.raises(FMICallException):
        e.initialize()
    assert any("half_space must be +1 or -1" in m for _, _, m in log)
    e.fmu.freeInstance()
    e = estimator(fmu_dir, tmp_path, version, {}, log=log)
    with pytest.raises(FMICallException) as info:
        e.set({"theta1": math.inf})
    assert info.value.status == 2
    e.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_state_round_trip_reproduces_the_stream(fmu_dir, tmp_path, sweep, version):
    theta1, theta2 = sweep
    e = estimator(fmu_dir, tmp_path, version, {"refresh_rate": 100.0, "window": 500})
    feed(e, theta1[:300], theta2[:300])
    state = e.get_state()
    blob = e.serialize_state(state)
    ahead = feed(e, theta1[300:900], theta2[300:900], start=300)
    restored = e.deserialize_state(blob)
    e.set_state(restored)
    assert feed(e, theta1[300:900], theta2[300:900], start=300) == ahead
    e.free_state(state)
    e.free_state(restored)
    e.close()
