"""Findings of docs/errata.md that no other test shows."""

import numpy as np

from receptance.studies.build import simulate_case
from receptance.studies.cases import load_case


def test_uio_and_reference15_are_one_scheme_without_delay():
    """N6: with d = 0 the UIO's omega is u_bar - v, the error the scheme of [15] adapts on."""
    base = ["plant.delay=0.0", 'predictor.kind="none"', "simulation.t_final=20.0"]
    uio = simulate_case(load_case("case1", [*base, 'compensation.kind="uio"']), progress=False)
    ref = simulate_case(load_case("case1", [*base, 'compensation.kind="reference15"']),
                        progress=False)
    scale = np.max(np.abs(uio.x))
    assert scale > 1.0  # the run moves
    np.testing.assert_allclose(ref.x, uio.x, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(ref.right, uio.right, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.left, uio.left, rtol=0, atol=1e-12)
    # and both estimate: the right break point moves from its initial value
    assert np.ptp(uio.right) > 0.1
