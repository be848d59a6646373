"""Pole assignment from receptances: the dissertation's gains and no-spillover properties."""

import numpy as np
import pytest

from receptance import DesignError, SecondOrderSystem
from receptance.control.assign import (
    CallableReceptance,
    complete_conjugates,
    full_assignment,
    partial_assignment,
)
from receptance.control.roots import (
    closed_loop_poles,
    delayed_loop_roots,
)


def nearest_rel(values, targets):
    return max(np.min(np.abs(values - t)) / max(1.0, abs(t)) for t in targets)


# ------------------------------------------------------------ dissertation values






def test_delayed_roots_match_delay_free_poles_for_tiny_delay(sys1):
    d = partial_assignment(sys1, ["1j"], ["-1+1j"])
    roots = delayed_loop_roots(sys1, d.F, d.G, 1e-3, count=4)
    assert nearest_rel(np.array([r.s for r in roots]), [-1 + 1j, -1 + 2j]) < 1e-2














def test_full_assignment_places_all_poles(sys1):
    targets = [-1 + 1j, -2 + 2j]
    d = full_assignment(sys1, targets)
    cl = closed_loop_poles(sys1, d.F, d.G)
    assert nearest_rel(cl, complete_conjugates(targets)) < 1e-10


def test_full_assignment_with_delay_roots(sys1):
    targets = [-0.5 + 1j, -0.8 + 2j]
    d = full_assignment(sys1, targets, delay=0.5)
    roots = delayed_loop_roots(sys1, d.F, d.G, 0.5, count=12)
    assert nearest_rel(np.array([r.s for r in roots]), complete_conjugates(targets)) < 1e-9


def test_callable_receptance_gives_same_design(sys1):
    e = sys1.eig()
    model = CallableReceptance(sys1.receptance, sys1.B, poles=e.values, right=e.right)
    a = partial_assignment(model, ["1j"], ["-1+1j"])
    b = partial_assignment(sys1, ["1j"], ["-1+1j"])
    np.testing.assert_allclose(a.F, b.F)
    np.testing.assert_allclose(a.G, b.G)


# ------------------------------------------------------------ properties




# ------------------------------------------------------------ bad input
def test_target_on_open_loop_pole(sys1):
    with pytest.raises(DesignError, match="open-loop pole"):
        partial_assignment(sys1, ["1j"], ["-1+2j"])


def test_unknown_pole_to_move(sys1):
    with pytest.raises(DesignError, match="not an open-loop eigenvalue"):
        partial_assignment(sys1, ["3j"], ["-1+1j"])


def test_real_target_for_complex_pair(sys1):
    with pytest.raises(DesignError, match="real pole needs a real target"):
        partial_assignment(sys1, ["1j"], [-2.0])


def test_repeated_targets_in_full(sys1):
    with pytest.raises(DesignError, match="twice"):
        full_assignment(sys1, [-1.0, -1.0, -2 + 1j])


def test_wrong_count_in_full(sys1):
    with pytest.raises(DesignError, match="2n = 4"):
        full_assignment(sys1, [-1 + 1j])


def test_uncontrollable_mode():
    # B excites only the symmetric mode [1, 1]: the antisymmetric mode -1 +- 2j is uncontrollable
    s = SecondOrderSystem(np.eye(2), [[1, -1], [-1, 1]], [[3, -2], [-2, 3]], [[1], [1]])
    with pytest.raises(DesignError, match="uncontrollable"):
        partial_assignment(s, ["-1+2j"], ["-2+2j"])


def test_uncontrollable_in_full_names_the_pole():
    s = SecondOrderSystem(np.eye(2), [[1, -1], [-1, 1]], [[3, -2], [-2, 3]], [[1], [1]])
    with pytest.raises(DesignError, match="singular"):
        full_assignment(s, [-1 + 1j, -2 + 2j])


def test_alpha_shape(sys2):
    with pytest.raises(DesignError, match="alpha"):
        partial_assignment(sys2, ["1j"], ["-1+1j"], alpha=[[1.0, 0.5, 2.0]])


def test_mismatched_move_to(sys1):
    with pytest.raises(DesignError, match="one target per pole"):
        partial_assignment(sys1, ["1j", "-1+2j"], ["-1+1j"])


def test_sampled_needs_Ts(sys1):
    with pytest.raises(DesignError, match="sample time"):
        partial_assignment(sys1, ["1j"], ["-1+1j"], domain="sampled")


def test_callable_without_eigen_data(sys1):
    model = CallableReceptance(sys1.receptance, sys1.B)
    with pytest.raises(DesignError, match="eigen data"):
        partial_assignment(model, ["1j"], ["-1+1j"])
    d = full_assignment(model, [-1 + 1j, -2 + 1j])
    assert d.F.shape == (1, 2)


def test_complete_conjugates():
    np.testing.assert_allclose(complete_conjugates([-1 + 1j, -2.0]), [-1 + 1j, -1 - 1j, -2.0])
    np.testing.assert_allclose(complete_conjugates([-1 + 1j, -1 - 1j]), [-1 + 1j, -1 - 1j])




@pytest.mark.parametrize(
    "kw, match",
    [
        ({"delay": -1.0}, "delay"),
        ({"delay": float("nan")}, "delay"),
        ({"delay": float("inf")}, "delay"),
        ({"delay": "soon"}, "delay"),
        ({"move": [complex("nan")]}, "move must be finite"),
        ({"move": [complex("inf+1j")]}, "move must be finite"),
        ({"to": [complex("nan+1j")]}, "to must be finite"),
        ({"move": ["one"]}, "move must be complex"),
    ],
)
def test_partial_assignment_refuses_nonsense_arguments(sys1, kw, match):
    # issue 17: delay=-1 returned a design; move=[nan] snapped to the first eigenvalue
    args = {"move": [1j], "to": [-1 + 1j], **kw}
    move, to = args.pop("move"), args.pop("to")
    with pytest.raises(DesignError, match=match):
        partial_assignment(sys1, move, to, **args)


def test_full_assignment_refuses_nonsense_arguments(sys1):
    with pytest.raises(DesignError, match="delay"):
        full_assignment(sys1, [-1 + 1j, -2 + 1j], delay=-1.0)
    with pytest.raises(DesignError, match="poles must be finite"):
        full_assignment(sys1, [complex("nan"), -2 + 1j])
