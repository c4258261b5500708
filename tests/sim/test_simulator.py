"""The stepping API: Simulator.advance, external rotor commands, batches, records."""

import numpy as np
import pytest

import octoftc
from octoftc.campaign.store import SCHEMA
from octoftc.errors import ConfigError
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import records as R
from octoftc.sim.engine import METRIC_KEYS, BatchSimulator, Simulator, simulate


def short(name="case1", **kw):
    return builtin_scenario(name).with_(duration_s=2.0, **kw)


def test_simulate_is_one_advance_and_equals_chunks():
    sc = short("case4")
    whole = simulate(sc)
    chunked = simulate(sc, chunk_steps=137)
    assert np.array_equal(whole.log, chunked.log)
    assert np.array_equal(whole.raw_metrics, chunked.raw_metrics)
    sim = Simulator(sc)
    assert sim.advance(500) == 500 and sim.t == pytest.approx(0.5) and not sim.done
    assert sim.result().partial
    assert sim.advance(10_000) == 1500 and sim.done and sim.advance(10) == 0
    assert np.array_equal(sim.result().log, whole.log)


def test_reset_repeats_and_a_new_seed_differs():
    sim = Simulator(short())
    sim.advance(300)
    a = sim.true_state
    sim.reset()
    sim.advance(300)
    assert np.array_equal(sim.true_state, a)
    sim.reset(seed=2)
    sim.advance(300)
    assert not np.array_equal(sim.true_state, a)
    with pytest.raises(ConfigError):
        sim.reset(seed=True)


def test_users_python_pd_controller_holds_a_hover():
    """A controller written in Python flies through advance(rotor_commands=...)."""
    sc = builtin_scenario("case1").with_(duration_s=3.0, **{"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
                                                            "trajectory.z_des_m": -1.0, "wind.enabled": False})
    sim = Simulator(sc)
    veh = octoftc.load_vehicle("storm8")
    B = octoftc.effectiveness_matrix(veh)
    Bp = np.linalg.pinv(B)
    m, g = veh.mass_kg, veh.gravity_mps2
    I = np.array(veh.inertia_kgm2)
    errs = []
    while not sim.done:
        x = sim.measured_state
        ez, wz = x[11] - (-1.0), x[5]
        Fz = -m * g - m * (8.0 * ez + 5.0 * wz)  # body z down: more negative = more thrust
        att, rates = x[0:3], x[6:9]
        moments = I * (-36.0 * att - 12.0 * rates)
        u = Bp @ np.array([Fz, *moments])
        sim.advance(1, rotor_commands=np.clip(u, 0.0, None))
        errs.append(abs(sim.true_state[11] + 1.0))
    res = sim.result()
    assert res.completed, res.failure
    assert max(errs[-1000:]) < 0.02  # it climbed to 1 m and holds it within 2 cm
    assert res.metrics["tilt_max_deg"] < 1.0


def test_external_commands_are_clipped_and_counted():
    sim = Simulator(short())
    sim.advance(5, rotor_commands=np.full(8, -1.0))
    assert np.all(sim.context.ls.clip == 5) and np.all(sim.context.ls.u == 0.0)
    with pytest.raises(ConfigError):
        sim.advance(1, rotor_commands=np.ones(3))


def test_batch_equals_single_runs_bit_for_bit():
    scs = [short("case2", seed=s) for s in (1, 2, 3)] + [short("case5", seed=4)]
    batch = BatchSimulator(scs)
    for _ in range(4):
        batch.advance(500)
    for sc, bs in zip(scs, batch.sims):
        single = simulate(sc)
        assert np.array_equal(bs.result().log, single.log)
        assert np.array_equal(bs.result().raw_metrics, single.raw_metrics)


def test_records_agree_with_their_declaration():
    res = simulate(short(log_every=7))
    names = [c[0] for c in res.channels]
    assert len(names) == len(set(names)) == res.log.shape[1] == R.LOG_FIXED + R.N_ROTOR_BLOCKS * 8
    assert res.log.shape[0] == -(-2000 // 7)
    assert np.all(np.isfinite(res.log))  # every column is written
    assert tuple(res.metrics) == METRIC_KEYS
    assert [f for f in SCHEMA.names if f in R.METRIC_NAMES] == list(R.METRIC_NAMES)
    assert res.raw_metrics.shape == (R.accumulator_size(8),)
    # the log's columns are the declared quantities
    t = res.channel("t")
    assert np.allclose(np.diff(t), 0.007)
    assert np.all(res.channel("fdi_version") == 0) and np.all(res.channel("mode") == 0)


def test_mode_over_time_is_what_was_flown():
    """Issue 12 item 4: a fault that never happens in the run is not reported."""
    sc = builtin_scenario("case4").with_(duration_s=20.0, log_every=0, **{"faults.onset_s": 100.0})
    m = simulate(sc).metrics
    assert m["mode"] == "full" and m["healthy_rotors"] == list(range(1, 9))
    assert m["mode_full_s"] == pytest.approx(20.0) and m["mode_no_yaw_s"] == 0.0
    m = simulate(sc.with_(**{"faults.onset_s": 5.0})).metrics
    assert m["mode"] == "no-yaw" and m["healthy_rotors"] == [4, 7, 8]
    assert m["mode_full_s"] == pytest.approx(5.0) and m["mode_no_yaw_s"] == pytest.approx(15.0)
