"""The feed-forward experiment of issue 15 (item 4): the disturbance observer in
:class:`~receptance.studies.disturbance.OmegaFeedForward` estimates an input step exactly
and cancels it through the delay; bad input refused."""

import numpy as np
import pytest

from receptance.errors import CaseFileError
from receptance.simulation.disturbance import InputDisturbance
from receptance.studies import delay as sd
from receptance.studies import disturbance as sdi


@pytest.fixture(scope="module")
def short():
    """Test case I's linear loop with a 0.5 s delay, from rest."""
    c = sd.linear_case("case1").with_changes({"plant.delay": 0.5})
    return c.with_changes({"simulation.x0": [0.0, 0.0], "simulation.xdot0": [0.0, 0.0]})


def test_a_step_is_cancelled(short):
    """Without feed-forward a step ``d`` settles at the static closed-loop receptance
    ``(K - B G)^-1 B d``; with it the observer (nominal model = true one) estimates ``d``
    and the feed-forward cancels it once it has crossed the delay."""
    d = np.array([0.1, 0.4])
    dist = InputDisturbance("step", amplitude=d[:, None])
    plain = sdi._ff_run(short, dist, 2, None, 60.0)
    ff = sdi._ff_run(short, dist, 2, 0.0, 60.0)
    s = short.system
    from receptance.studies.design import design_gains

    G = design_gains(short).G
    static = np.linalg.solve(s.K - s.B @ G, s.B)[:, 0][None, :] * d[:, None]  # (2, n)
    np.testing.assert_allclose(plain.x[-1], static, rtol=1e-4, atol=1e-9)
    assert np.all(np.abs(ff.x[-1]) < 1e-4 * np.max(np.abs(static)))


def test_the_wrapper_leaves_the_loop_alone_without_disturbance(short):
    """With ``w = 0`` the observer sees nothing (exact nominal model): the same run."""
    dist = InputDisturbance("step", amplitude=[[0.0]])
    a = sdi._ff_run(short.with_changes({"simulation.x0": [0.5, 0.0]}), dist, 1, None, 20.0)
    b = sdi._ff_run(short.with_changes({"simulation.x0": [0.5, 0.0]}), dist, 1, 0.0, 20.0)
    np.testing.assert_allclose(b.x, a.x, atol=1e-9)


def test_feedforward_bias_needs_a_uio():
    with pytest.raises(CaseFileError, match="uio"):
        sdi.feedforward_bias(sd.linear_case("case1"), [0.1])
    with pytest.raises(CaseFileError, match="> 0 Hz"):
        sdi.feedforward_rejection("case1", [0.0])
