"""Saturation, backlash and the drifting dead zone's schedule (issue 14): the reference maps."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from receptance.control.nonlinear.actuators import (
    Backlash,
    DeadZoneSchedule,
    Saturation,
    backlash,
    saturation,
)
from receptance.errors import ModelError, ReceptanceError

finite = st.floats(-20, 20, allow_nan=False, allow_infinity=False)
width = st.floats(0, 3, allow_nan=False, allow_infinity=False)


@given(finite, st.floats(0.01, 5), st.floats(0.01, 5))
def test_saturation_branches(u, up, lo):
    y = float(saturation(u, up, -lo))
    expected = up if u > up else (-lo if u < -lo else u)
    assert y == expected


@pytest.mark.parametrize(("up", "lo"), [(1.0, 0.5), (-1.0, -2.0), (0.0, -1.0), (np.nan, -1)])
def test_saturation_limits_must_bracket_zero(up, lo):
    with pytest.raises(ModelError, match="bracket zero|NaN"):
        saturation(0.0, up, lo)
    with pytest.raises(ReceptanceError):
        Saturation(up, lo)


def test_saturation_infinite_side_and_per_input():
    s = Saturation([2.0, np.inf], [-1.0, -3.0])
    out = s([[5.0, 5.0], [-5.0, -5.0]])
    np.testing.assert_array_equal(out, [[2.0, 5.0], [-1.0, -3.0]])
    np.testing.assert_array_equal(Saturation(2.0).lower, [-2.0])


def _play_continuous(u, r, l, y0):
    """The play operator by its definition on a finely resampled path (independent check)."""
    y = y0
    out = []
    for uk in u:
        # move the input there in small increments; the output follows the gap's edges
        if uk - y > r:
            y = uk - r
        elif y - uk > l:
            y = uk + l
        out.append(y)
    return np.array(out)


@given(st.lists(finite, min_size=1, max_size=40), width, width, st.floats(-1, 1))
def test_backlash_equals_definition(u, r, l, y0):
    y = backlash(np.array(u), r, l, initial=y0)
    np.testing.assert_allclose(y, _play_continuous(u, r, l, y0), rtol=0, atol=1e-12)
    # the output never leaves the band [u - b_r, u + b_l]
    assert np.all(y >= np.array(u) - r - 1e-12) and np.all(y <= np.array(u) + l + 1e-12)


def test_backlash_holds_inside_gap_and_follows_outside():
    # increase past the gap, then reverse: the output holds while the gap is crossed
    u = np.array([0.0, 0.5, 2.0, 1.8, 1.0, 0.0])
    y = backlash(u, 0.25, 0.25)
    np.testing.assert_allclose(y, [0.0, 0.25, 1.75, 1.75, 1.25, 0.25])
    # asymmetric = symmetric with total play plus an output offset, once engaged on both sides
    t = np.linspace(0, 20, 2001)
    s = 3 * np.sin(t)
    ya = backlash(s, 0.4, 0.1)
    ys = backlash(s, 0.25, 0.25)
    np.testing.assert_allclose(ya[500:], ys[500:] - 0.15, atol=1e-12)


def test_backlash_per_input_and_errors():
    b = Backlash([0.1, 0.2], initial=[0.0, 1.0])
    y = b(np.zeros((3, 2)))
    np.testing.assert_allclose(y[:, 0], 0.0)
    np.testing.assert_allclose(y[:, 1], 0.2)  # pulled back to the edge of the gap u + b_l
    np.testing.assert_allclose(b.width, [0.2, 0.4])
    with pytest.raises(ModelError, match="negative"):
        Backlash(-0.1)
    with pytest.raises(ModelError, match="negative"):
        backlash([0.0], 0.1, -1.0)


def test_schedule_kinds():
    st_ = DeadZoneSchedule.step(2.0, 0.1, 0.3, 0.2, 0.4)
    r, l_ = st_.at([0.0, 1.99, 2.0, 5.0])
    np.testing.assert_allclose(r[:, 0], [0.1, 0.1, 0.3, 0.3])
    np.testing.assert_allclose(l_[:, 0], [0.2, 0.2, 0.4, 0.4])
    ra = DeadZoneSchedule.ramp(1.0, 3.0, [0.0, 1.0], [1.0, 1.0])
    r, _ = ra.at([0.0, 2.0, 4.0])
    np.testing.assert_allclose(r, [[0.0, 1.0], [0.5, 1.0], [1.0, 1.0]])
    si = DeadZoneSchedule.sinusoid(0.5, 1.0, 0.5)
    r, l_ = si.at(np.array([0.5]))
    np.testing.assert_allclose(r, [[1.5]])
    np.testing.assert_allclose(si.extremes[0], [0.5])
    ta = DeadZoneSchedule.table([0.0, 1.0, 3.0], [0.1, 0.3, 0.3], [0.0, 0.0, 0.2])
    r, l_ = ta.at([-1.0, 0.5, 2.0, 9.0])
    np.testing.assert_allclose(r[:, 0], [0.1, 0.2, 0.3, 0.3])
    np.testing.assert_allclose(l_[:, 0], [0.0, 0.0, 0.1, 0.2])
    co = DeadZoneSchedule.constant([0.5, 0.2])
    np.testing.assert_allclose(co.at(np.zeros(3))[1], [[0.5, 0.2]] * 3)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: DeadZoneSchedule.table([0.0, 1.0, 1.0], [0, 1, 2]), "strictly increasing"),
        (lambda: DeadZoneSchedule.table([0.0, 2.0, 1.0], [0, 1, 2]), "strictly increasing"),
        (lambda: DeadZoneSchedule.step(1.0, -0.1, 0.2), "negative"),
        (lambda: DeadZoneSchedule.sinusoid(1.0, 0.2, 0.3), "amplitude"),
        (lambda: DeadZoneSchedule.ramp(2.0, 1.0, 0.1, 0.2), "end time"),
        (lambda: DeadZoneSchedule("wobble", [], [[0]], [[0]]), "unknown"),
    ],
)
def test_schedule_errors(make, match):
    with pytest.raises(ModelError, match=match):
        make()
