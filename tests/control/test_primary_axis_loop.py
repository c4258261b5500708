"""The primary-axis and auto controller kinds in the project's loop (octoftc.sim.engine.simulate):
short closed loops of a relaxed set, quad-x with one rotor lost, the in-flight switch, and the
engine / sweep integration (design for the reported set, DesignError -> no-design row)."""

from __future__ import annotations

import numpy as np
import pytest

from octoftc.errors import ConfigError, DesignError
from octoftc.scenarios.builtin import RELAXED, SPIN, builtin_scenario
from octoftc.sim.engine import Simulator, simulate

HOLD = {"trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0, "trajectory.z_des_m": 0.0,
        "trajectory.ramp_s": 0.0}


def hover(name, duration_s=8.0, after_s=4.0, **kw):
    """A built-in, flown as a hover hold at the start point (faults at t = 0, wind and noise on)."""
    return builtin_scenario(name).with_(duration_s=duration_s, after_s=after_s, **HOLD, **kw)


def spin_rate_dps(res):
    return abs(res.metrics["yaw_rate_mean_dps"])


@pytest.mark.parametrize("name", ["case4-jr1e-4-spin", "quadx-1lost"])
def test_spins_up_from_the_fault_and_holds_position(name):
    """From a level hover, rotors lost at t = 0: the controller spins up to the relaxed hover
    (about 1085 deg/s) and holds the point in gusts and noise."""
    res = simulate(hover(name))
    assert res.completed, res.failure
    m = res.metrics
    assert m["mode"] == "no-yaw"
    assert 900.0 < spin_rate_dps(res) < 1300.0, m["yaw_rate_mean_dps"]
    assert m["position_rms_error_m"] < 0.05 and m["position_max_error_m"] < 0.15, m["position_max_error_m"]
    assert m["tilt_rms_deg"] < 5.0


def test_a_relaxed_set_holds_at_its_tilted_hover():
    """{1, 2, 3}: no level hover at all (class relaxed). Started by ``initial.state =
    "relaxed-hover"`` at the design's relaxed hover (a relaxed set cannot spin up from a level
    start: test_spin_up_forces_tilt_exactly_on_the_relaxed_sets), it holds the point for 5 s in
    gusts and noise, spinning at the hover's rate with its tilt."""
    from octoftc.campaign.classify import classify_mask
    from octoftc.control import primary_axis as pa
    from octoftc.plant.equilibria import equilibrium_state

    w = [1.0, 1, 1, 0, 0, 0, 0, 0]
    cls = classify_mask("11100000", vehicle="storm8")
    assert cls.hover_class == "relaxed" and cls.relaxed_tilt_deg > 5.0
    sc = builtin_scenario("case4-spin").with_(**{"faults.effectiveness": w, "initial.state": "relaxed-hover"},
                                              duration_s=5.0, after_s=1.0, **HOLD)
    sim = Simulator(sc)
    h = pa.operating_point(sc.controller, sim.vehicle, np.array(w))
    assert h.tilt_deg > 5.0
    np.testing.assert_array_equal(sim.true_state, equilibrium_state(h.axis, h.body_rate, h.body_velocity))
    sim.advance(5000)
    res = sim.result()
    assert res.completed, res.failure
    m = res.metrics
    assert m["start"] == "relaxed-hover"
    assert m["position_max_error_m"] < 0.2
    assert abs(m["tilt_rms_deg"] - h.tilt_deg) < 3.0, (m["tilt_rms_deg"], h.tilt_deg)
    assert abs(spin_rate_dps(res) - abs(np.degrees(h.body_rate[2]))) < 0.1 * abs(np.degrees(h.body_rate[2]))


def test_relaxed_start_is_the_plants_equilibrium_and_auto_picks_it_only_for_relaxed_sets():
    """initial.state: the relaxed-hover start is a fixed point of the plant with the start's rotor
    commands (rates and body velocity constant, no climb); ``auto`` starts a relaxed set there and a
    level set level, bit for bit as ``level`` does."""
    from octoftc.plant.dynamics import state_derivative
    from octoftc.sim.engine import prepare

    rel = builtin_scenario("case4-spin").with_(**{"faults.effectiveness": [1.0, 1, 1, 0, 0, 0, 0, 0],
                                                  "initial.state": "auto"}, duration_s=0.5, **HOLD)
    p = prepare(rel)
    assert p.start == "relaxed-hover" and np.linalg.norm(p.x0[6:9]) > 10.0  # spinning
    xd = state_derivative(p.x0, p.u0, p.vehicle, effectiveness=np.array(rel.faults.effectiveness))
    assert np.max(np.abs(xd[6:9])) < 1e-5 and np.max(np.abs(xd[3:6])) < 1e-5 and abs(xd[11]) < 1e-9, xd
    lvl = builtin_scenario("case4-spin").with_(duration_s=0.5, **HOLD)
    assert prepare(lvl.with_(**{"initial.state": "auto"})).start == "level"
    a, b = simulate(lvl.with_(**{"initial.state": "auto"})), simulate(lvl)
    assert a.metrics["start"] == b.metrics["start"] == "level"
    np.testing.assert_array_equal(a.log, b.log)


def test_relaxed_start_needs_faults_from_t0_and_a_relaxed_hover():
    sc = builtin_scenario("case4-spin").with_(**{"initial.state": "relaxed-hover", "faults.onset_s": 2.0})
    with pytest.raises(ConfigError) as e:
        simulate(sc.with_(duration_s=0.1))
    assert e.value.field == "initial.state" and "t = 0" in str(e.value)
    none = builtin_scenario("case1").with_(**{"initial.state": "relaxed-hover", "faults.effectiveness": [0.0] * 8},
                                           duration_s=0.1)
    with pytest.raises(DesignError) as e:  # a property of the set: a sweep's no-design row
        simulate(none)
    assert e.value.field == "initial.state" and "no relaxed hover" in str(e.value)


@pytest.mark.parametrize("change, field, words", [
    ({"modes.select": "rank"}, "modes.select", "modes.select = 'trim'"),
    ({"fdi.delay_s": 0.01}, "fdi.delay_s", "fdi.delay_s must be 0"),  # the cause, not fdi.kind (issue 25 item 31)
    ({"fdi.reported_effectiveness": [1.0, 1, 1, 0.5, 0, 0, 0, 0]}, "fdi.reported_effectiveness",
     "reported_effectiveness must be absent"),
    ({"geometry": "printed"}, "initial.state", "geometry = 'ring'"),
])
def test_relaxed_start_refuses_what_would_not_fly_its_hover(change, field, words):
    """A start in the hover of the full-rank relaxed {1, 2, 3, 4} needs the report to be that set
    from t = 0 with yaw given up, and the ring geometry the primary-axis design is made on;
    otherwise the run is refused before the flight, naming the field."""
    from octoftc.sim.engine import prepare

    sc = builtin_scenario("case4-spin-trim").with_(**{"faults.effectiveness": [1.0, 1, 1, 1, 0, 0, 0, 0],
                                                      "initial.state": "relaxed-hover"})
    assert prepare(sc).start == "relaxed-hover"
    with pytest.raises(ConfigError) as e:
        prepare(sc.with_(**change))
    assert e.value.field == field and words in str(e.value), str(e.value)


def test_auto_flies_the_trim_aware_rule_whatever_modes_select_says():
    """Kind auto's mode rule is the trim-aware one (hook MODE_SELECT), so its relaxed-hover start is
    accepted under modes.select = 'rank' too, and the resolved scenario records 'trim'."""
    from octoftc.sim.engine import prepare

    sc = builtin_scenario("case4-spin-trim").with_(**{"faults.effectiveness": [1.0, 1, 1, 1, 0, 0, 0, 0],
                                                      "initial.state": "relaxed-hover", "modes.select": "rank"})
    p = prepare(sc.with_(controller={"kind": "auto"}))
    assert p.start == "relaxed-hover" and p.scenario.modes.select == "trim"


def test_in_flight_switch_from_smc_to_primary_axis():
    """kind auto: SMC while the report is full; rotors 1, 2, 5, 6, 3 fail one after the other and
    at the last (Case 4's set) the primary-axis controller takes over and spins up, at J_r = 1e-4
    where the SMC alone diverges in Case 4 (docs/spinning.md)."""
    ev = [{"rotor": r, "onset_s": t, "effectiveness": 0.0} for r, t in zip((1, 2, 5, 6, 3), (1.0, 2.0, 3.0, 4.0, 5.0))]
    sc = builtin_scenario("case1").with_(vehicle="storm8-jr1e-4", duration_s=13.0, after_s=9.0,
                                         **{"controller": {"kind": "auto"}, "faults.events": ev}, **HOLD)
    res = simulate(sc)
    assert res.completed, res.failure
    m = res.metrics
    assert m["mode_full_s"] == pytest.approx(5.0, abs=0.01) and m["mode"] == "no-yaw"
    assert 900.0 < spin_rate_dps(res) < 1300.0
    assert m["position_max_error_m"] < 0.2 and m["tilt_rms_deg"] < 5.0
    r = res.channel("r")
    t = res.channel("t")
    assert np.max(np.abs(r[t < 5.0])) < np.radians(30.0)  # yaw held by the SMC before the switch


def test_primary_axis_designs_for_the_reported_set_in_flight():
    """The design flown is the reported set's, installed when the report arrives (nothing before the
    flight); a named controller.effectiveness is a study of a known set (recorded as foreknowledge)."""
    from octoftc.sim.design_table import set_index

    rep = [1.0, 0, 0, 0, 1, 0, 0, 0]
    sc = builtin_scenario("case5-spin").with_(**{"fdi.reported_effectiveness": rep},
                                              **{"faults.effectiveness": [1.0, 0, 0, 0, 0.9, 0, 0, 0]})
    sim = Simulator(sc.with_(duration_s=0.01))
    assert not np.any(sim.prepared.cp.ready)
    sim.advance(1)
    j = set_index(rep)
    assert int(sim.context.ls.report.design[0]) == j and sim.prepared.cp.w_design[j].tolist() == rep
    assert sim.result().metrics["foreknowledge"] == []
    # an explicit controller.effectiveness wins over the report
    sim = Simulator(sc.with_(duration_s=0.01, **{"controller.effectiveness": [0.0, 0, 0, 1, 0, 0, 1, 1]}))
    assert sim.prepared.cp.fixed == 0 and sim.prepared.cp.w_design[0].tolist() == [0.0, 0, 0, 1, 0, 0, 1, 1]
    assert sim.result().metrics["foreknowledge"] == ["controller.effectiveness"]


def test_no_design_is_a_design_error_and_a_no_design_sweep_row():
    from octoftc.campaign import build_spec
    from octoftc.campaign.runner import run_chunk

    # a single rotor within 10 000 rpm: its relaxed hovers need 12 600 rpm or more, so none exists
    single = builtin_scenario("case4-spin").with_(**{"faults.effectiveness": [1.0, 0, 0, 0, 0, 0, 0, 0],
                                                     "limits.rotor_speed_max_rpm": 10000.0})
    # the set is reported at the first step and has no design: the run ends there, naming it
    res = simulate(single.with_(duration_s=0.01))
    assert not res.completed and res.failure["time_s"] == 0.0 and res.failure["healthy_rotors"] == [1]
    assert "no relaxed hover" in res.failure["reason"]
    # a design named for the set is made before the flight: a DesignError (exit 2), as before
    with pytest.raises(DesignError) as e:
        simulate(single.with_(duration_s=0.01, **{"controller.effectiveness": [1.0, 0, 0, 0, 0, 0, 0, 0]}))
    assert isinstance(e.value, ConfigError) and "no relaxed hover" in str(e.value)
    spec = build_spec(scenario="case4-spin", healthy="10000000,00010011", duration_s=2.0, after_s=1.0,
                      rotor_speed_max_rpm=10000.0)
    rows = run_chunk(spec.to_json(), [0, 1])
    by = {r["mask"]: r for r in rows}
    assert by["10000000"]["outcome"] == "no-design" and not by["10000000"]["completed"]
    assert by["10000000"]["position_rms_error_m"] is None and by["10000000"]["steps"] == 0
    assert by["00010011"]["outcome"] == "survived" and by["00010011"]["hover_class"] == "level-spinning"
    import pyarrow as pa

    from octoftc.campaign.store import SCHEMA

    pa.Table.from_pylist(rows, schema=SCHEMA)  # both rows fit the stored schema


def test_spin_builtins_are_primary_axis_with_wind_and_noise():
    for name in SPIN:
        sc = builtin_scenario(name)
        assert sc.controller.kind == "primary-axis" and sc.wind.enabled and sc.noise.enabled
        assert sc.duration_s == 65.0


def test_trim_subset_flies_a_full_rank_level_spinning_set_from_the_fault():
    """{4,5,6,7,8}: full rank, no yaw-holding hover; its least-|N| level yaw-free trim runs the
    pair {4, 8}. controller.rotors = "trim" with the trim-subset allocator spins up on the pair
    (rotors 5, 6, 7 get no command) and holds the point; the kind is joint where no subset applies."""
    from octoftc.allocation.trim_subset import subset_mask
    from octoftc.plant.vehicle import load_vehicle

    w = [0.0, 0, 0, 1, 1, 1, 1, 1]
    assert subset_mask(load_vehicle("storm8"), w).tolist() == [0, 0, 0, 1, 0, 0, 0, 1]
    assert subset_mask(load_vehicle("storm8"), [1.0] * 8).tolist() == [1.0] * 8
    res = simulate(hover("case4-spin-trim", **{"faults.effectiveness": w}))
    assert res.completed, res.failure
    m = res.metrics
    assert m["position_max_error_m"] < 0.15 and m["tilt_rms_deg"] < 5.0
    assert 900.0 < spin_rate_dps(res) < 1300.0
    assert np.all(np.asarray(m["rotor_speed_max_rpm"])[[4, 5, 6]] == 0.0)


def test_reproduce_report_has_the_spin_section():
    from octoftc.analysis.report import spin_section

    good = simulate(hover("quadx-1lost")).metrics
    bad = simulate(hover("quadx-1lost", **{"controller": {"kind": "smc"}})).metrics  # the SMC cannot fly it
    assert not bad["completed"]
    text = "\n".join(spin_section({"quadx-1lost": good, "quadx-2opp": bad}))
    row_good = next(r for r in text.splitlines() if r.startswith("| quadx-1lost"))
    row_bad = next(r for r in text.splitlines() if r.startswith("| quadx-2opp"))
    assert row_good.endswith("| met |") and "quad-x, [1, 2, 3]" in row_good
    assert row_bad.endswith("**not met** |") and "| no (" in row_bad


@pytest.mark.parametrize("seed", [1, 4])
def test_in_flight_switch_with_the_kalman_detector(seed):
    """The same sequence as Case 4's sequential failures (1, 2, 5, 6, 3), 2 s apart, with the FDI
    issue's best detector (fdi.kind = "kalman") instead of the oracle: each loss is isolated within
    0.1 s without false alarms, the report leaves full mode at the yaw loss and auto's primary-axis
    controller spins up and holds the point (docs/spinning.md, "The in-flight switch")."""
    ev = [{"rotor": r, "onset_s": t, "effectiveness": 0.0} for r, t in zip((1, 2, 5, 6, 3), (2.0, 4.0, 6.0, 8.0, 10.0))]
    sc = builtin_scenario("case1").with_(vehicle="storm8-jr1e-4", duration_s=18.0, after_s=14.0, seed=seed,
                                         **{"controller": {"kind": "auto"}, "fdi": {"kind": "kalman"},
                                            "faults.events": ev}, **HOLD)
    res = simulate(sc)
    assert res.completed, res.failure
    m = res.metrics
    fdi = m["fdi"]
    assert fdi["kind"] == "kalman" and fdi["false_alarms"] == 0
    for e in fdi["events"]:
        assert e["isolated_correctly"] and 0.0 <= e["delay_s"] < 0.1, e
    assert 10.0 < m["mode_full_s"] < 10.1 and m["mode"] == "no-yaw"
    assert 900.0 < spin_rate_dps(res) < 1300.0
    assert m["position_max_error_m"] < 0.2 and m["tilt_rms_deg"] < 5.0


def test_a_relaxed_set_flies_the_manoeuvre_from_its_hover():
    """{1, 2, 3} from its relaxed hover through the 65-s manoeuvre in gusts and noise: with the hover
    design (schedule "auto" on a relaxed set) it completes within 0.15 m RMS and 30 deg of tilt; the
    spin-up schedule with the level sets' margin (0.15), the design before issue 9's measurements,
    drifts by more than 0.5 m RMS and tips past 45 deg (docs/spinning.md, section 5b)."""
    sc = builtin_scenario("case4-spin-trim").with_(**{"faults.effectiveness": [1.0, 1, 1, 0, 0, 0, 0, 0],
                                                      "initial.state": "relaxed-hover"})
    res = simulate(sc)
    assert res.completed, res.failure
    assert res.metrics["start"] == "relaxed-hover" and res.metrics["position_rms_error_m"] < 0.15
    assert res.metrics["tilt_max_deg"] < 30.0
    old = simulate(sc.with_(**{"controller.schedule": "spin-up"}))
    assert not old.completed or (old.metrics["position_rms_error_m"] > 0.5 and old.metrics["tilt_max_deg"] > 45.0)


def test_relaxed_start_respects_the_runs_tilt_guard_and_rotor_limit():
    """The relaxed-hover start is refused (DesignError naming limits.tilt_max_deg, a sweep's no-design
    row) when the hover sits beyond the run's tilt guard: storm8 {1, 8} at 60.4 deg under the default
    60 deg; case4-spin-trim's 80-deg guard admits it. With limits.rotor_speed_max_rpm the design and
    the start use that limit (engine.design_vehicle): {1, 2, 3}'s free hover needs 11 608 rpm, its
    start at 10 000 rpm stays within it and is still a fixed point of the plant."""
    from octoftc.plant.dynamics import state_derivative
    from octoftc.sim.engine import prepare

    pair = {"faults.effectiveness": [1.0, 0, 0, 0, 0, 0, 0, 1], "initial.state": "relaxed-hover"}
    with pytest.raises(DesignError) as e:
        prepare(builtin_scenario("case4-spin").with_(**pair))
    assert e.value.field == "limits.tilt_max_deg" and "60.8 deg" in str(e.value)
    p = prepare(builtin_scenario("case4-spin-trim").with_(**pair))
    assert p.start == "relaxed-hover" and p.scenario.limits.tilt_max_deg == 80.0
    w = [1.0, 1, 1, 0, 0, 0, 0, 0]
    sc = builtin_scenario("case4-spin-trim").with_(**{"faults.effectiveness": w, "initial.state": "relaxed-hover"})
    assert np.sqrt(prepare(sc).u0).max() > 11000.0
    lim = prepare(sc.with_(**{"limits.rotor_speed_max_rpm": 10000.0}))
    # within the limit, and every rotor keeps thrust_headroom (5 %) of its largest thrust in reserve
    assert np.sqrt(lim.u0).max() <= 10000.0 * np.sqrt(1 - sc.controller.thrust_headroom) * (1 + 1e-9)
    xd = state_derivative(lim.x0, lim.u0, lim.vehicle, effectiveness=np.array(w))
    assert np.max(np.abs(xd[6:9])) < 1e-5 and abs(xd[11]) < 1e-9, xd


@pytest.mark.parametrize("name", [n for n in RELAXED if sum(v > 0 for v in RELAXED[n][1]) == 1])
def test_a_single_rotor_flies_the_manoeuvre_from_its_hover(name):
    """One healthy rotor (built-ins ``storm8-1rotor``, rotor 2 at 16.6 deg, and ``quadx-3lost``,
    Mueller & D'Andrea's quadrotor with three propellers lost, 45.4 deg): the thrust is the only
    input (the single-rotor design), the joint allocator maps the thrust alone (mode none), and
    from its relaxed hover the vehicle flies the 65-s manoeuvre in gusts and noise within 0.1 m
    position RMS, at the hover's tilt and spin rate."""
    from octoftc.control import primary_axis as pa

    sc = builtin_scenario(name)
    assert sc.initial.state == "relaxed-hover" and sc.controller.kind == "primary-axis"
    sim = Simulator(sc)
    w = np.asarray(sc.faults.effectiveness, dtype=float)
    sim.advance(1)
    from octoftc.sim.design_table import set_index

    assert sim.prepared.cp.single[set_index(w)]
    h = pa.operating_point(sc.controller, sim.vehicle, w)
    res = simulate(sc)
    assert res.completed, res.failure
    m = res.metrics
    assert m["mode"] == "none" and m["position_rms_error_m"] < 0.1, m["position_rms_error_m"]
    assert abs(m["tilt_rms_deg"] - h.tilt_deg) < 2.0, (m["tilt_rms_deg"], h.tilt_deg)
    r_bar = abs(np.degrees(h.body_rate[2]))
    assert abs(spin_rate_dps(res) - r_bar) < 0.05 * r_bar, (spin_rate_dps(res), r_bar)


def test_thrust_headroom_holds_a_hover_whose_least_tilt_solution_sits_on_the_rotor_limit():
    """storm8 {1, 2} within 10 000 rpm: its least-tilt relaxed hover (26.4 deg) runs rotor 2 at exactly
    10 000 rpm, where the LQR cannot raise it. Designed there (thrust_headroom = 0) the hold falls away
    within 4 s even in still air; the default design keeps 5 % of each rotor's thrust in reserve
    (27.8 deg, rotors <= 9747 rpm) and holds in gusts and noise. The limit is the plant's: the
    rotor speeds flown never exceed it."""
    sc = builtin_scenario("case4-spin-trim").with_(**{
        "faults.effectiveness": [1.0, 1, 0, 0, 0, 0, 0, 0], "faults.onset_s": 0.0, "initial.state": "auto",
        "limits.rotor_speed_max_rpm": 10000.0, "trajectory.amplitude_m": 0.0, "trajectory.climb_s": 0.0,
        "trajectory.z_des_m": 0.0, "trajectory.ramp_s": 0.0, "duration_s": 8.0, "log_every": 0})
    at_limit = simulate(sc.with_(**{"controller.thrust_headroom": 0.0, "wind.enabled": False,
                                    "noise.enabled": False}))
    assert not at_limit.completed and at_limit.failure["time_s"] < 5.0
    res = simulate(sc)
    assert res.completed and res.metrics["position_rms_error_m"] < 0.05
    assert res.start == "relaxed-hover"
    from octoftc.sim.engine import prepare

    assert np.sqrt(prepare(sc).u0).max() <= 10000.0 * np.sqrt(0.95) * (1 + 1e-9)
    assert max(res.metrics["rotor_speed_max_rpm"]) <= 10000.0 * (1 + 1e-12)
