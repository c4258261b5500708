"""The reference loop of issue 23 (benchmarks/reference_loop.py) and its benchmark
(benchmarks/bench_reference.py) keep working: a smoke test, never a timing.

The reference flies Case 1 with the project's own kernels and the engine's random draws, so
besides staying bounded it must fly the stage loop's flight: the same position error, up to a
floating-point order (the stage loop's numbers may change by such an order, issue 23; a larger
difference means the two loops no longer fly the same vehicle, gains or equations)."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_reference  # noqa: E402
import reference_loop  # noqa: E402

from octoftc.scenarios.builtin import builtin_scenario  # noqa: E402
from octoftc.sim.engine import simulate  # noqa: E402

#: Long enough to end the climb (10 s) and measure the error after it; about 12 ms compiled.
DURATION_S = 12.0


@pytest.fixture(scope="module")
def short_case1():
    return builtin_scenario("case1").with_(duration_s=DURATION_S, log_every=0)


@pytest.fixture(scope="module")
def flown(short_case1):
    ref = reference_loop.Reference(short_case1)
    ref.reset()
    ref.run()
    return ref


def test_reference_flies_case1_bounded_and_on_track(flown):
    assert flown.k == int(round(DURATION_S / 1e-3))
    assert np.all(np.isfinite(flown.x))
    assert flown.acc[reference_loop.ACC_N] == pytest.approx(2000)  # the steps after the climb
    assert 0.0 < flown.position_rms_m < 0.2  # m; 0.028 at seed 1
    assert flown.position_max_m < 0.2
    assert abs(flown.x[11] - (-10.0)) < 0.2  # at the climb's altitude (z down)


def test_reference_flies_the_stage_loops_flight(flown, short_case1):
    m = simulate(short_case1).metrics
    assert m["completed"]
    assert flown.position_rms_m == pytest.approx(m["position_rms_error_m"], rel=1e-6)
    assert flown.position_max_m == pytest.approx(m["position_max_error_m"], rel=1e-6)


def test_reference_flies_again_after_reset(short_case1):
    ref = reference_loop.Reference(short_case1)
    ref.reset(seed=3, n_steps=500)
    assert ref.run() == 500
    with pytest.raises(RuntimeError):
        ref.run()
    ref.reset(seed=3, n_steps=500)
    assert ref.run() == 500 and np.all(np.isfinite(ref.x))


def test_reference_refuses_a_faulty_case():
    with pytest.raises(ValueError, match="healthy"):
        reference_loop.Reference(builtin_scenario("case2"))


def test_bench_main_runs_with_tiny_sizes(tmp_path, capsys):
    out = tmp_path / "bench.json"
    res = bench_reference.main(["--steps", "200", "--rounds", "2", "--json", str(out)])
    assert json.loads(out.read_text())["steps"] == 200
    for label in ("reference", "metrics only", "full log"):
        assert len(res["per round [us/step]"][label]) == 2
        assert math.isfinite(res[label]["best [us/step]"]) and res[label]["best [us/step]"] > 0
    assert "ratio" in capsys.readouterr().out
