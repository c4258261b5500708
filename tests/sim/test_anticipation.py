"""No stage knows the future (docs/architecture.md, "No anticipation").

The true fault schedule reaches only the plant's actuator stage and the oracle, and the oracle's
output is its report. So the log up to time T must be bit-identical whether or not the scenario has
further fault events after T: for every registered kind (each controller, detector and allocator in
at least one combination, the oracle with and without delay), on schedules drawn by Hypothesis
(random rotors, onsets, partial values, ramps, propeller and motor faults).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from octoftc.scenarios.builtin import builtin_scenario
from octoftc.sim.engine import Simulator
from octoftc.sim.registry import ALLOCATORS, CONTROLLERS, FDI_KINDS

T_CUT = 1.2  # s: the log is compared up to here
DURATION = 2.0  # s

#: (controller, fdi, allocation) combinations covering every registered kind; the kinds' usual
#: pairings (the rates kind takes set points from outside and is covered by the Gymnasium tests).
COMBOS = [
    ("smc", {"kind": "oracle"}, "joint"),
    ("smc", {"kind": "oracle", "delay_s": 0.05}, "blocks"),
    ("smc", {"kind": "kalman"}, "joint"),
    ("smc", {"kind": "smo"}, "joint"),
    ("smc", {"kind": "thrust-balance"}, "joint"),
    ("px4", {"kind": "oracle"}, "seqdesat"),
    ("indi", {"kind": "oracle"}, "wls"),
    ("auto", {"kind": "kalman"}, "joint"),
    ("auto", {"kind": "oracle", "delay_s": 0.02}, "joint"),
    ("primary-axis", {"kind": "oracle"}, "trim-subset"),
]


def test_the_combinations_cover_every_registered_kind():
    kinds_c = {c for c, _, _ in COMBOS} | {"rates"}
    kinds_f = {f["kind"] for _, f, _ in COMBOS}
    kinds_a = {a for _, _, a in COMBOS}
    assert kinds_c == set(CONTROLLERS) and kinds_f == set(FDI_KINDS) and kinds_a == set(ALLOCATORS)


def _event(rotor, onset, w, ramp, kind):
    return {"rotor": rotor, "onset_s": onset, "effectiveness": w, "ramp_s": ramp, "kind": kind}


@st.composite
def schedules(draw):
    """(events before T_CUT, events after T_CUT) on distinct rotors of the storm8."""
    rotors = draw(st.permutations(list(range(1, 9))))
    n_before = draw(st.integers(0, 2))
    n_after = draw(st.integers(1, 3))
    value = st.one_of(st.just(0.0), st.floats(0.3, 0.9))
    kind = st.sampled_from(["propeller", "motor"])
    ramp = st.sampled_from([0.0, 0.0, 0.3])
    before = [_event(r, draw(st.floats(0.2, T_CUT - 0.3)), draw(value), draw(ramp), draw(kind))
              for r in rotors[:n_before]]
    after = [_event(r, draw(st.floats(T_CUT + 0.01, DURATION - 0.05)), draw(value), draw(ramp), draw(kind))
             for r in rotors[n_before:n_before + n_after]]
    return before, after


def _log_before(sc, events, cut):
    sim = Simulator(sc.with_(**{"faults.events": events}))
    sim.advance(int(round(DURATION / sc.dt_s)))
    log = sim.log
    t = log[:, 0]
    return log[t < cut], sim.result()


def _base(controller, fdi, allocation):
    sc = builtin_scenario("case1").with_(duration_s=DURATION, log_every=1, controller={"kind": controller},
                                         fdi=fdi, allocation={"kind": allocation})
    if controller == "primary-axis":  # the yaw-free controller hovers Case 5's pair, failed in flight
        sc = sc.with_(**{"modes.select": "trim", "limits.tilt_max_deg": 80.0, "controller.rotors": "trim"})
    return sc


@pytest.mark.slow
@pytest.mark.parametrize("controller,fdi,allocation", COMBOS,
                         ids=[f"{c}-{f['kind']}{'-delay' if 'delay_s' in f else ''}-{a}" for c, f, a in COMBOS])
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(sched=schedules())
def test_the_log_before_T_does_not_depend_on_faults_after_T(controller, fdi, allocation, sched):
    before, after = sched
    sc = _base(controller, fdi, allocation)
    cut = T_CUT
    a, ra = _log_before(sc, before, cut)
    b, rb = _log_before(sc, before + after, cut)
    if not ra.completed and ra.failure["time_s"] < cut:
        cut = ra.failure["time_s"]  # both ended before T: compare what both flew
    n = min(len(a), len(b))
    assert n > 0
    np.testing.assert_array_equal(a[:n], b[:n])
    # the designs installed before T are the same, in the same order
    ia = [e for e in ra.extra["reconfigurations"] if e["time_s"] < T_CUT]
    ib = [e for e in rb.extra["reconfigurations"] if e["time_s"] < T_CUT]
    assert ia == ib


@pytest.mark.slow
def test_a_late_partial_loss_changes_nothing_before_it_under_kalman_and_auto():
    """The issue's pair: controller auto with kalman, rotors 1, 2, 5, 6, 3 lost at 20-40 s; adding a
    partial loss of rotor 8 at 55 s changes no logged channel before 55 s (it changed 56 of 86 from
    40.002 s on when the design was made before the flight for the final set)."""
    events = [_event(r, t, 0.0, 0.0, "propeller") for r, t in ((1, 20.0), (2, 25.0), (5, 30.0), (6, 35.0),
                                                              (3, 40.0))]
    sc = builtin_scenario("case1").with_(controller={"kind": "auto"}, fdi={"kind": "kalman"}, duration_s=56.0,
                                         log_every=10)

    def log(evs):
        sim = Simulator(sc.with_(**{"faults.events": evs}))
        sim.advance(56000)
        lg = sim.log
        return lg[lg[:, 0] < 55.0]

    a = log(events)
    b = log(events + [_event(8, 55.0, 0.5, 0.0, "propeller")])
    assert a.shape == b.shape and a.shape[0] > 5000
    differing = [j for j in range(a.shape[1]) if not np.array_equal(a[:, j], b[:, j])]
    assert differing == []
