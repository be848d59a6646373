"""delayed_loop_roots' node levels: the default (small collocation first, doubled until two
levels agree) finds the same rightmost roots as the largest collocation alone."""

import numpy as np
import pytest

from receptance.control.roots import _char_matrix, _freq_scale, delayed_loop_roots
from receptance.studies.cases import load_case
from receptance.studies.design import design_gains


def _top(system, delay):
    # the node count the function used alone before its levels (its largest level)
    return int(min(120, max(30, 12 * delay * _freq_scale(system))))


@pytest.mark.parametrize("name", ["case1", "case2", "case3", "case4"])
@pytest.mark.parametrize("scale", [1.0, 0.3, 2.0])
def test_levels_give_the_roots_of_the_largest_collocation(name, scale):
    case = load_case(name)
    system = case.controller_model
    d = design_gains(case)
    delay = case.delay * scale
    fast = delayed_loop_roots(system, d.F, d.G, delay, count=6)
    ref = delayed_loop_roots(system, d.F, d.G, delay, count=6, nodes=_top(system, delay))
    assert len(fast) == len(ref) == 6
    for a, b in zip(fast, ref, strict=True):
        assert abs(a.s - b.s) <= 1e-8 * max(1.0, abs(b.s))
        # and each is a root: the characteristic matrix is singular there
        T, _ = _char_matrix(system, d.F, d.G, delay, a.s)
        sv = np.linalg.svd(T, compute_uv=False)
        assert sv[-1] / sv[0] < 1e-8
