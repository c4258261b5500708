"""In-flight reconfiguration from the report alone (docs/spinning.md, "In-flight reconfiguration").

The loop's reconfiguration stage installs the reported set's designs (mode, primary-axis design,
trim subset) from the design table when the report changes; the table holds a design per set,
built ahead or on first use, the same either way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoftc.allocation.modes import MODE_FULL, MODE_NO_YAW
from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim import design_table as DT
from octoftc.sim.engine import Simulator, prepare, simulate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _events(order, t0=20.0, gap=5.0, w=0.0):
    return [{"rotor": r, "onset_s": t0 + k * gap, "effectiveness": w} for k, r in enumerate(order)]


def inflight(fdi="kalman", order=(1, 2, 3, 5, 6), **kw):
    sc = builtin_scenario("case1").with_(controller={"kind": "auto"}, fdi={"kind": fdi},
                                         **{"faults.events": _events(order)})
    return sc.with_(**kw) if kw else sc


def test_the_in_flight_configuration_is_one_line():
    sc = builtin_scenario("case1").with_(controller={"kind": "auto"})
    assert sc.allocation.kind == "trim-subset" and sc.controller.primary_axis.rotors == "trim"
    prep = prepare(sc)
    assert prep.scenario.modes.select == "trim"  # the kind's mode rule, recorded in the resolved scenario
    assert prep.table is not None and prep.foreknowledge == ()
    # nothing designed before the flight: every slot of the primary-axis table is empty
    assert not np.any(prep.cp.pa.ready) and prep.cp.pa.fixed == -1


@pytest.mark.slow
def test_smc_to_primary_axis_in_flight_under_kalman_on_a_set_never_named():
    """Rotors 1, 2, 3, 5, 6 fail 5 s apart; the intermediate set {4,5,6,7,8} is full rank but hovers
    level only while spinning. Nothing in the scenario names a set: kalman isolates each loss, the
    reconfiguration stage switches to the primary-axis design of the reported set, and the flight
    completes (it crashed at 32 s with every detector when designs were made before the flight)."""
    res = simulate(inflight("kalman"))
    assert res.completed, res.failure
    rc = res.extra["reconfigurations"]
    sets = [tuple(e["healthy_rotors"]) for e in rc]
    assert sets[:4] == [tuple(range(1, 9)), tuple(range(2, 9)), tuple(range(3, 9)), (4, 5, 6, 7, 8)]
    spin = rc[3]
    assert spin["mode"] == "no-yaw" and spin["design"] is not None and 30.0 <= spin["time_s"] < 30.1
    # yaw stays free from then on. Rotors 5 and 6 may fail unseen: the design for {4..8} allocates
    # over its trim subset alone, so a rotor it keeps at rest loses nothing when it fails
    assert all(e["mode"] != "full" for e in rc[3:]) and set(sets[-1]) >= {4, 7, 8}
    m = res.metrics
    assert m["foreknowledge"] == [] and m["fdi_false_alarms"] == 0
    assert m["mode_no_yaw_s"] + m["mode_roll_only_s"] > 30.0  # yaw given up from 30 s on
    assert m["position_rms_error_m"] < 0.10


def test_a_mis_isolated_report_is_flown_with_the_reported_sets_design():
    """The oracle reports rotors 1, 2, 3, 5, 6 lost when the truth is 1, 2, 3, 6, 7: the design
    installed (and flown) is the reported set's, {4,7,8}, never the true {4,5,8}."""
    rep = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0]
    sc = builtin_scenario("case1").with_(controller={"kind": "auto"}, duration_s=21.0,
                                         fdi={"kind": "oracle", "reported_effectiveness": rep},
                                         **{"faults.events": _events((1, 2, 3, 6, 7), gap=0.0)})
    sim = Simulator(sc)
    sim.advance(21000)
    s_rep, s_true = DT.set_index(rep), DT.set_index([0, 0, 0, 1, 1, 0, 0, 1])
    assert int(sim.context.ls.report.design[0]) == s_rep
    pa = sim.prepared.cp.pa
    assert pa.ready[s_rep] == 1 and pa.ready[s_true] == 0
    np.testing.assert_array_equal(pa.w_design[s_rep], rep)
    assert [e["healthy_rotors"] for e in sim.reconfigurations][-1] == [4, 7, 8]


def test_trim_aware_mode_works_with_any_detector():
    """modes.select = "trim" used to be decided before the flight and needed the oracle."""
    sc = builtin_scenario("case1").with_(fdi={"kind": "kalman"}, **{"modes.select": "trim"})
    prep = prepare(sc)
    assert prep.lp.rc.enabled and prep.table is not None
    B = np.asarray(prep.lp.P.B)
    veh = prep.vehicle
    w = DT.set_weights(DT.set_index([0, 0, 0, 1, 1, 1, 1, 1]), 8)  # {4..8}: level only while spinning
    assert DT.trim_aware_mode(B, w, veh.weight_N, np.inf) == MODE_NO_YAW
    assert DT.trim_aware_mode(B, np.ones(8), veh.weight_N, np.inf) == MODE_FULL


def test_set_index_round_trips():
    for s in (1, 17, 136, 255):
        assert DT.set_index(DT.set_weights(s, 8)) == s
    assert DT.set_index([1.0, 0.5, 0.0, 1e-3]) == 0b1011
    assert DT.set_index_kernel(np.array([1.0, 0.5, 0.0, 1e-3])) == 0b1011


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty design-table cache (the disk folder and the process's shared memo)."""
    monkeypatch.setenv("OCTOFTC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(DT, "_SHARED", {})
    return tmp_path


def _same_entry(a, b):
    assert a["mode"] == b["mode"] and set(a) == set(b)
    for part in ("controller", "allocation"):
        if part in a:
            assert (a[part] is None) == (b[part] is None)
            if a[part] is not None:
                assert set(a[part]) == set(b[part])
                for f in a[part]:
                    np.testing.assert_array_equal(np.asarray(a[part][f]), np.asarray(b[part][f]), err_msg=f)


QUAD = builtin_scenario("quadx-1lost").with_(controller={"kind": "auto"}, **{"faults.effectiveness": None,
                                                                            "modes.select": "rank"})


def test_the_table_is_the_same_built_ahead_or_lazily_and_on_disk(fresh_cache):
    ahead = prepare(QUAD).table
    assert ahead.build_all() == 15  # every set of the quad designed now
    files = sorted(p.name for p in ahead.folder.glob("*.npz"))
    assert len(files) == 15
    DT._SHARED.clear()
    lazy = prepare(QUAD).table  # a new process would read these from disk
    for s in (1, 5, 7, 11, 15):
        _same_entry(lazy.entry(s), ahead._design(s))
    assert lazy.built == 0  # nothing designed again: read from disk


def test_a_flight_is_the_same_whether_its_designs_were_on_disk_or_made_in_flight(fresh_cache):
    sc = QUAD.with_(duration_s=12.0, **{"faults.events": _events((4,), t0=11.0)})
    a = simulate(sc)  # the {1,2,3} design is made when the loss is reported
    assert [e["healthy_rotors"] for e in a.extra["reconfigurations"]] == [[1, 2, 3, 4], [1, 2, 3]]
    DT._SHARED.clear()
    b = simulate(sc)  # now read from disk
    np.testing.assert_array_equal(a.log, b.log)
    np.testing.assert_array_equal(a.raw_metrics, b.raw_metrics)


def test_the_table_key_follows_the_design_options(fresh_cache):
    k0 = prepare(QUAD).table.key
    assert prepare(QUAD.with_(seed=9, duration_s=5.0, fdi={"kind": "kalman"})).table.key == k0  # run fields
    assert prepare(QUAD.with_(**{"controller.primary_axis.q_axis": 300.0})).table.key != k0
    assert prepare(QUAD.with_(**{"limits.rotor_speed_max_rpm": 9000.0})).table.key != k0
    assert prepare(QUAD.with_(vehicle="storm8", **{"faults.effectiveness": None})).table.key != k0


def test_a_corrupt_entry_is_rebuilt_with_a_message(fresh_cache):
    t = prepare(QUAD).table
    good = t.entry(7)
    path = t.folder / "7.npz"
    path.write_bytes(b"not a zip file")
    DT._SHARED.clear()
    t2 = prepare(QUAD).table
    with pytest.warns(RuntimeWarning, match="could not be read"):
        e = t2.entry(7)
    _same_entry(e, good)
    assert t2.built == 1 and np.load(path)["mode"] == good["mode"]  # written again, readable


def test_primary_axis_on_a_reported_set_without_design_ends_the_run_naming_it():
    """hexa {3}: no hover with one rotor of that spin direction (class none); the primary-axis kind
    has nothing else to fly it with."""
    sc = builtin_scenario("hexa-1lost").with_(controller={"kind": "primary-axis"}, duration_s=3.0,
                                              **{"faults.effectiveness": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                                                 "modes.select": "trim"})
    res = simulate(sc)
    assert not res.completed and res.failure["healthy_rotors"] == [3]
    assert res.failure["reason"].startswith("no design") and res.failure["time_s"] == 0.0


def test_design_table_cli_builds_every_entry(fresh_cache):
    def cli(*a):
        return subprocess.run([sys.executable, "-m", "octoftc.cli", *a], capture_output=True, text=True, cwd=ROOT,
                              env=dict(os.environ, OCTOFTC_CACHE_DIR=str(fresh_cache)), timeout=900)

    r = cli("design-table", "case1", "--vehicle", "quad-x")
    assert r.returncode == 0, r.stderr
    assert "15 sets): 15 designed now, 0 already on disk" in r.stdout
    r = cli("design-table", "case1", "--vehicle", "quad-x")
    assert "0 designed now, 15 already on disk" in r.stdout
    r = cli("design-table", "case1", "--controller", "nosuch")
    assert r.returncode == 2 and "controller.kind" in r.stderr


def test_jit_equals_no_jit_through_a_reconfiguration():
    """A loss at 0.05 s reported by the oracle: the loop pauses, the primary-axis design of {4..8} is
    installed, and the step resumes; with the JIT disabled the same functions give the same log."""
    code = ("import json; from tests.sim.test_reconfiguration import short;"
            "from octoftc.sim.engine import simulate;"
            "r = simulate(short()); print(json.dumps([r.log.tolist(), r.extra['reconfigurations']]))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    log, rc = json.loads(out.stdout)
    jit = simulate(short())
    assert rc == jit.extra["reconfigurations"] and len(rc) == 2
    np.testing.assert_allclose(np.array(log), jit.log, rtol=1e-9, atol=1e-9)


def short():
    return inflight("oracle", order=(1, 2, 3), duration_s=0.15, log_every=1).with_(
        **{"faults.events": _events((1, 2, 3), t0=0.05, gap=0.0)})


def test_deterministic_through_a_reconfiguration():
    a = simulate(short().with_(seed=4))
    b = simulate(short().with_(seed=4))
    np.testing.assert_array_equal(a.log, b.log)
