"""delayed_loop_roots on single-DOF plants: its residual is scale-aware for a 1 x 1
characteristic matrix (relative to ``||T||`` alone it would be 1 everywhere), so the
rightmost roots it returns are the true ones, in order, none missed.

The true roots come from elsewhere: the Lambert W function where the delay equation
factors into first-order ones, Newton on the scalar characteristic function from a
fine grid of starting points otherwise."""

import numpy as np
import pytest
from scipy.special import lambertw

from receptance.control.roots import delayed_loop_roots
from receptance.models.system import SecondOrderSystem


def _lambert_roots(a, w, tau, branches=40):
    """Roots of ``(s + a)^2 = w e^{-s tau}``: ``s + a = r e^{-s tau/2}`` with ``r = +-sqrt(w)``,
    i.e. ``s = -a + (2/tau) W_k(r (tau/2) e^{a tau/2})`` over the branches ``k``."""
    out = []
    for r in (np.sqrt(complex(w)), -np.sqrt(complex(w))):
        arg = r * tau / 2 * np.exp(a * tau / 2)
        for k in range(-branches, branches + 1):
            out.append(-a + 2 / tau * complex(lambertw(arg, k)))
    return np.array(out)


def _grid_newton_roots(m, c, k, bf, bg, tau, re=(-12.0, 4.0), im=60.0):
    """Roots of ``m s^2 + (c - bf e^{-s tau}) s + k - bg e^{-s tau}`` in a box, by Newton
    from every point of a fine grid (deduplicated, each checked)."""
    def f(s):
        e = np.exp(-s * tau)
        return m * s * s + (c - bf * e) * s + k - bg * e, e

    def df(s, e):
        return 2 * m * s + c - bf * e + tau * e * (bf * s + bg)

    x, y = np.meshgrid(np.linspace(re[0] - 4, re[1] + 2, 60), np.linspace(-im - 10, im + 10, 400))
    s = (x + 1j * y).ravel()
    for _ in range(60):
        v, e = f(s)
        with np.errstate(all="ignore"):
            s = s - v / df(s, e)
    v, e = f(s)
    scale = abs(m * s * s) + abs(c * s) + abs(k) + abs(e) * (abs(bf * s) + abs(bg))
    good = np.isfinite(s) & (np.abs(v) <= 1e-10 * scale)
    good &= (s.real >= re[0]) & (s.real <= re[1]) & (np.abs(s.imag) <= im)
    roots: list[complex] = []
    for z in s[good]:
        if all(abs(z - r) > 1e-6 * max(1.0, abs(z)) for r in roots):
            roots.append(complex(z))
    return np.array(roots)


def _assert_rightmost(found, true, count):
    """``found`` are the ``count`` rightmost of ``true``, in order (conjugates both listed)."""
    true = true[np.argsort(-true.real)]
    assert len(found) == count
    got = np.array([r.s for r in found])
    # in decreasing real part
    assert np.all(np.diff(got.real) <= 1e-9 * max(1.0, np.abs(got).max()))
    # each is a true root ...
    for z in got:
        assert np.min(np.abs(true - z)) <= 1e-8 * max(1.0, abs(z)), z
    # ... and none missed: every true root right of the last one found is in the list
    last = got.real.min()
    right = true[true.real > last + 1e-8 * max(1.0, abs(last))]
    for z in right:
        assert np.min(np.abs(got - z)) <= 1e-8 * max(1.0, abs(z)), z
    # and the residual is meaningful: small at a root, not 1 or NaN
    assert all(0 <= r.residual < 1e-8 for r in found)


@pytest.mark.parametrize("a, w, tau", [
    (0.5, 4.0, 0.3),    # real sqrt(w): a real root right of a ladder of pairs
    (0.5, -9.0, 0.3),   # imaginary sqrt(w): pairs only
    (2.0, -40.0, 1.2),  # a long delay: an unstable pair, many roots close together
])
def test_single_dof_roots_match_lambert_w(a, w, tau):
    # m = 1, c = 2a, k = a^2, B G = w, F = 0: (s + a)^2 = w e^{-s tau}
    system = SecondOrderSystem([[1.0]], [[2 * a]], [[a * a]], [[1.0]])
    true = _lambert_roots(a, w, tau)
    found = delayed_loop_roots(system, [[0.0]], [[w]], tau, count=8)
    _assert_rightmost(found, true, 8)


@pytest.mark.parametrize("m, c, k, b, f, g, tau", [
    (2.0, 0.3, 5.0, 1.5, -0.4, -3.0, 0.2),
    (1.0, 0.05, 40.0, 1.0, 0.8, 25.0, 0.05),  # a scaled plant: residual must not depend on it
])
def test_single_dof_roots_match_grid_newton(m, c, k, b, f, g, tau):
    system = SecondOrderSystem([[m]], [[c]], [[k]], [[b]])
    found = delayed_loop_roots(system, [[f]], [[g]], tau, count=6)
    lo = min(r.s.real for r in found) - 1.0
    true = _grid_newton_roots(m, c, k, b * f, b * g, tau, re=(lo, 40.0),
                              im=max(abs(r.s.imag) for r in found) + 20)
    _assert_rightmost(found, true, 6)


def test_single_dof_residual_scales_out():
    # the same plant in other units (M, C, K, B G all times 1e6) gives the same roots and
    # residuals: the residual is relative to the sizes of T's terms
    args = ([[1.0]], [[0.4]], [[9.0]], [[1.0]])
    base = delayed_loop_roots(SecondOrderSystem(*args), [[-0.2]], [[-3.0]], 0.4, count=6)
    big = delayed_loop_roots(SecondOrderSystem(*(np.array(x) * 1e6 for x in args)),
                             [[-0.2]], [[-3.0]], 0.4, count=6)
    assert len(base) == len(big) == 6
    for x, y in zip(base, big, strict=True):
        assert abs(x.s - y.s) <= 1e-9 * max(1.0, abs(x.s))
        assert x.residual < 1e-8 and y.residual < 1e-8


def test_design_of_a_single_dof_case_reports_its_delayed_roots(tmp_path):
    # what `receptance design` shows: the rightmost roots of the delayed loop of a 1-DOF case
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_case

    path = tmp_path / "one.toml"
    path.write_text('name = "one"\ndescription = "1-DOF, delayed"\n'
                    '[plant]\nM = [[1.0]]\nC = [[0.0]]\nK = [[4.0]]\nB = [[1.0]]\ndelay = 0.3\n'
                    '[design]\nmethod = "partial"\nmove = ["2j"]\nto = ["-1+2j"]\n'
                    'domain = "continuous"\n')
    out = design_case(load_case(str(path)), roots=6)
    F, G = float(out.design.F[0, 0]), float(out.design.G[0, 0])
    found = out.delayed_roots
    true = _grid_newton_roots(1.0, 0.0, 4.0, F, G, 0.3,
                              re=(min(r.s.real for r in found) - 1.0, 40.0),
                              im=max(abs(r.s.imag) for r in found) + 20)
    _assert_rightmost(found, true, 6)


@pytest.mark.parametrize("count", [0, -1, 2.5, True])
def test_a_count_that_is_not_a_positive_whole_number_is_refused(count):
    from receptance.errors import DesignError

    system = SecondOrderSystem([[1.0]], [[0.1]], [[4.0]], [[1.0]])
    with pytest.raises(DesignError, match="count must be a whole number"):
        delayed_loop_roots(system, [[-1.0]], [[-1.0]], 0.3, count=count)


@pytest.mark.parametrize("a, w, tau", [(1.0, 0.5, 0.3), (1.0, 0.5, 3.0), (0.5, 0.2, 1.0),
                                       (2.0, -6.0, 0.6), (2.0, -6.0, 1.5), (2.0, -6.0, 3.0),
                                       (0.5, -1.0, 0.5), (0.5, -1.0, 2.0), (1.0, 1.5, 0.1)])
def test_closed_loop_stable_of_a_single_dof_loop_follows_the_lambert_roots(a, w, tau):
    """``closed_loop_stable`` decides a single-DOF delayed loop from delayed_loop_roots alone
    (its former special case for n = 1 is gone): stable iff the rightmost Lambert-W root of
    ``(s + a)^2 = w e^{-s tau}`` lies in the left half-plane."""
    from receptance.control.frequency import closed_loop_stable

    system = SecondOrderSystem([[1.0]], [[2 * a]], [[a * a]], [[1.0]])
    rightmost = _lambert_roots(a, w, tau).real.max()
    assert abs(rightmost) > 1e-3  # not on the boundary
    assert closed_loop_stable(system, [[0.0]], [[w]], delay=tau) == (rightmost < 0)
