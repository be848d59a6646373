"""Frequency views out to python-control: FrequencyResponse.to_frd (issue 16, item 5)."""

import control
import numpy as np
import pytest

from receptance.control.assign import partial_assignment
from receptance.control.frequency import (
    frequency_grid,
    margins,
    open_loop,
    predictor_open_loop,
)
from receptance.models.frf.data import FRFData
from receptance.studies.cases import load_case


@pytest.fixture(scope="module")
def case1():
    sys = load_case("case1").system
    d = partial_assignment(sys, ["1j"], ["-1+1j"])
    return sys, d.F, d.G


def test_delay_free_loop_equals_python_controls_own(case1):
    sys, F, G = case1
    w = frequency_grid(sys, points=400)
    frd = open_loop(sys, F, G, w).to_frd()
    assert isinstance(frd, control.FrequencyResponseData)
    assert frd.dt == 0 and np.array_equal(frd.omega, w)
    # L = -[G F] (sI - A)^-1 Bs, realised and evaluated by python-control itself
    A, Bs = sys.first_order()
    ss = control.ss(A, Bs, -np.hstack([G, F]), np.zeros((sys.m, sys.m)))
    want = ss.frequency_response(w).frdata
    got = frd.frdata if hasattr(frd, "frdata") else frd.fresp
    assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want))


def test_delayed_and_predictor_loops_margins_agree_with_python_control(case1):
    sys, F, G = case1
    tau = 0.2
    w = frequency_grid(sys, delay=tau, points=4000)
    for loop in (open_loop(sys, F, G, w, delay=tau),
                 predictor_open_loop(sys, F, G, w, delay=tau)):
        frd = loop.to_frd()
        got = frd.frdata if hasattr(frd, "frdata") else frd.fresp
        assert np.array_equal(np.moveaxis(got, -1, 0), loop.values)
        gm, pm, sm, wpc, wgc, _ = control.stability_margins(frd)
        ours = margins(loop)
        assert np.isfinite(ours.phase_margin) and np.isfinite(ours.gain_margin)
        # python-control works on the grid alone, ours refines on the exact loop: on this
        # fine grid they agree to ~1e-12 (measured), asserted with room
        assert pm == pytest.approx(ours.phase_margin, rel=1e-8)
        assert wgc == pytest.approx(ours.gain_crossover, rel=1e-8)
        assert gm == pytest.approx(ours.gain_margin, rel=1e-8)
        assert wpc == pytest.approx(ours.phase_crossover, rel=1e-8)
        assert sm == pytest.approx(ours.stability_margin, rel=1e-5)


def test_sampled_loop_keeps_its_sample_time(case1):
    sys, F, G = case1
    Ts = 0.1
    w = frequency_grid(sys, Ts=Ts, points=300)
    frd = open_loop(sys, F, G, w, Ts=Ts).to_frd()
    assert frd.dt == Ts and frd.omega[-1] <= np.pi / Ts


def test_frd_round_trip_through_measured_data(case1):
    sys, _, _ = case1
    from receptance.control.frequency import receptance_response

    w = frequency_grid(sys, points=200)
    H = receptance_response(sys, w)
    data = FRFData.from_frd(H.to_frd())
    assert np.max(np.abs(data.H - H.values)) <= 1e-14 * np.max(np.abs(H.values))
