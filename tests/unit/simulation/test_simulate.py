"""The simulation engine: exact stepping, delay line, noise, batches, divergence, errors."""

import numpy as np
import pytest

from receptance.control.controller import Controller
from receptance.errors import SimulationError
from receptance.simulation.simulate import NoiseSpec, TruePlant, simulate
from receptance.studies.build import simulate_case
from receptance.studies.cases import load_case


def _pd(sys_, Ts=0.1):
    # a stabilising delay-free loop for Test case I (F1, G1)
    return Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), Ts, inverse="none")


def test_exact_stepping_matches_solve_ivp(sys1):
    """ZOH stepping of the plant agrees with RK45 at tight tolerances (linear loop, delay)."""
    plant = TruePlant(sys1, 0.2, alpha_M=0.1, alpha_K=-0.05)
    kw = dict(t_final=4.0, h=0.01, x0=[1.0, -0.5], xdot0=[0.2, 0.0], record_every=0.01)
    ex = simulate(plant, _pd(sys1), **kw)
    ref = simulate(plant, _pd(sys1), method="reference", **kw)
    assert np.max(np.abs(ex.x - ref.x)) < 1e-6
    assert np.max(np.abs(ex.xdot - ref.xdot)) < 1e-6
    assert np.max(np.abs(ex.x)) > 0.1  # the trajectory is not trivial


def test_free_response_matches_matrix_exponential(sys1):
    import scipy.linalg as sla

    c = Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.1, inverse="none")
    r = simulate(TruePlant(sys1, 0.0), c, t_final=2.0, h=0.01, x0=[1.0, 0.0], xdot0=[0.0, 0.0])
    A, _ = sys1.first_order()
    xi = sla.expm(A * 2.0) @ np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(r.x[-1, 0], xi[:2], atol=1e-12)


def test_delay_line_shifts_the_input(sys1):
    """A held pulse from the controller reaches the plant exactly D steps later."""

    class Pulse:
        dt = Ts = 0.01
        needs_ubar = False
        v = np.zeros((1, 1))
        predicted_state = (np.zeros((1, 2)), np.zeros((1, 2)))
        estimates = None
        omega = None

        def reset(self, batch=1):
            self.k = 0

        def step(self, x, xdot, ubar=None):
            self.k += 1
            return np.array([[1.0 if self.k == 1 else 0.0]])

    r = simulate(TruePlant(sys1, 0.3), Pulse(), t_final=0.6, h=0.01, x0=[0, 0], xdot0=[0, 0],
                 record_every=0.01)
    moved = np.flatnonzero(np.abs(r.xdot[:, 0, 0]) > 0)
    assert moved[0] == 31  # input applied over [0.30, 0.31): velocity nonzero from t = 0.31
    assert r.delay_steps[0] == 30


def test_noise_like_simulink_band_limited_white_noise():
    spec = NoiseSpec(1e-3, 0.1, seed=7)
    s = spec.samples(20000, 4, 1)
    assert s.var(axis=0) == pytest.approx(np.full((1, 4), 1e-3 / 0.1), rel=0.05)
    corr = np.corrcoef(s[:, 0, :].T)
    assert np.max(np.abs(corr - np.eye(4))) < 0.05  # independent channels
    np.testing.assert_array_equal(s, NoiseSpec(1e-3, 0.1, seed=7).samples(20000, 4, 1))
    other = NoiseSpec(1e-3, 0.1, seed=[7, 8]).samples(10, 4, 2)
    assert not np.allclose(other[:, 0], other[:, 1])


def test_noise_is_held_over_its_sample_time(sys1):
    c = Controller(np.zeros((1, 2)), np.zeros((1, 2)), 0.01, inverse="none")

    class Spy(Controller):
        def step(self, x, xdot, ubar=None):
            self.seen.append(x[0, 0])
            return super().step(x, xdot, ubar)

    spy = Spy(c.F, c.G, 0.01, inverse="none")
    spy.seen = []
    simulate(TruePlant(sys1, 0.0), spy, t_final=0.5, h=0.01, x0=[0, 0], xdot0=[0, 0],
             noise=NoiseSpec(1e-3, 0.1, 3))
    seen = np.array(spy.seen)
    assert np.all(seen[:10] == seen[0]) and seen[10] != seen[0]


def test_batch_equals_individual_runs():
    case = load_case("case4")
    rights = [[0.5], [0.3]]
    batch = simulate_case(case, batch_overrides={"plant.dead_zone.right": rights,
                                                 "simulation.model_error.alpha_K": [0.0, 0.05]},
                          t_final=20.0)
    for b, (r, aK) in enumerate(zip(rights, [0.0, 0.05], strict=True)):
        one = simulate_case(load_case("case4", [f"plant.dead_zone.right=[{r[0]}]",
                                                f"simulation.model_error.alpha_K={aK}"]),
                            t_final=20.0)
        np.testing.assert_allclose(batch.x[:, b], one.x[:, 0], atol=1e-12)
        np.testing.assert_allclose(batch.right[:, b], one.right[:, 0], atol=1e-12)


def test_divergence_is_reported_without_inf_or_nan(sys1):
    c = Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")
    r = simulate(TruePlant(sys1, 5.0), c, t_final=400.0, h=0.01, x0=[3, 1], xdot0=[0.2, 0.1],
                 divergence_limit=1e3)
    assert r.diverged[0] and 0 < r.diverged_at[0] < 400
    assert r.t[-1] <= r.diverged_at[0] + 0.1
    for name, arr in r.arrays().items():
        if name != "diverged_at":
            assert np.all(np.isfinite(arr)), name
    m = r.metrics()
    assert m["diverged"] is True and m["diverged_at"] == pytest.approx(r.diverged_at[0])


def test_bad_inputs(sys1):
    c = _pd(sys1)
    kw = dict(t_final=1.0, x0=[0, 0], xdot0=[0, 0])
    with pytest.raises(SimulationError, match="Ts"):
        simulate(TruePlant(sys1, 0.0), c, h=0.03, **kw)
    with pytest.raises(SimulationError, match="delay must be >= 0"):
        TruePlant(sys1, -0.1)
    # a true delay between steps is no error any more (exact: tests above)
    assert simulate(TruePlant(sys1, 0.105), c, h=0.01, **kw).delay_steps[0] == \
        pytest.approx(10.5)
    with pytest.raises(SimulationError, match="NaN"):
        simulate(TruePlant(sys1, 0.0), c, h=0.01, t_final=1.0, x0=[np.nan, 0], xdot0=[0, 0])
    with pytest.raises(SimulationError, match="h"):
        simulate(TruePlant(sys1, 0.0), c, h=0.0, **kw)
    with pytest.raises(SimulationError, match="magnitudes"):
        TruePlant(sys1, 0.0, [0.9], [-0.75])


def test_case_level_errors():
    from receptance.errors import DesignError

    with pytest.raises(SimulationError, match="multiple"):
        simulate_case(load_case("case1", ["predictor.kind='none'", "simulation.step=0.03"]))
    # a nominal delay between steps is realised by the controller to the nearest step and
    # kept exact by the true plant (tests/unit/studies/test_realised_delay.py)
    r = simulate_case(load_case("case1", ["plant.delay=5.005", "simulation.t_final=10"]))
    assert r.delay_steps[0] == pytest.approx(500.5)
    with pytest.raises(DesignError, match="gain"):
        simulate_case(load_case("case1", ["compensation.gain_right=[0.0]"]))
    with pytest.raises(DesignError, match="gain"):
        simulate_case(load_case("case1", ["compensation.gain_left=[-0.15]"]))
    with pytest.raises(SimulationError, match="NaN"):
        simulate_case(load_case("case1"), batch_overrides={"simulation.x0": [[np.nan, 0.0]]})


def test_true_delay_with_alpha_tau_is_exact_not_rounded(sys1):
    plant = TruePlant(sys1, 0.5, alpha_tau=0.013)  # 0.5065 s = 50.65 steps of 0.01
    r = simulate(plant, _pd(sys1), t_final=0.5, h=0.01, x0=[0, 0], xdot0=[0, 0])
    assert r.delay_steps[0] == pytest.approx(50.65, abs=1e-12)
    D, eps = plant.delay_split(0.01, 1)
    assert D[0] == 50 and eps[0] == pytest.approx(0.65, abs=1e-12)
    # a multiple of h in decimal stays whole (5 s at 0.01 s: 500 steps, no fraction)
    D, eps = TruePlant(sys1, 5.0).delay_split(0.01, 1)
    assert D[0] == 500 and eps[0] == 0.0


def _fixed_gains():
    return Controller(np.array([[-2.0, -2.0]]), np.array([[-1.0, -1.0]]), 0.1, inverse="none")


@pytest.mark.parametrize("tau", [0.0537, 0.0049, 0.5312])
def test_a_delay_between_steps_equals_a_100x_finer_step(sys1, tau):
    """The input switches inside a step: exact, like a step 100x finer where the delay is
    whole (the controller samples at Ts = 0.1 s in both)."""
    # 8 s: 80 controller samples, each with a switch inside a step (20 s before; fast tier)
    kw = dict(t_final=8.0, x0=[1.0, 0.5], xdot0=[0.0, 0.0], record_every=0.1)
    a = simulate(TruePlant(sys1, tau), _fixed_gains(), h=0.01, **kw)
    b = simulate(TruePlant(sys1, tau), _fixed_gains(), h=0.0001, **kw)
    assert a.delay_steps[0] == pytest.approx(tau / 0.01) and float(b.delay_steps[0]).is_integer()
    assert np.max(np.abs(a.x - b.x)) < 1e-9  # measured 1.8e-13 (tau = 0.0537)
    assert np.max(np.abs(a.x)) > 0.5
    ref = simulate(TruePlant(sys1, tau), _fixed_gains(), h=0.01, method="reference", **kw)
    assert np.max(np.abs(ref.x - a.x)) < 1e-6  # solve_ivp over the two sub-intervals


def test_a_fractional_delay_is_not_the_rounded_one(sys1):
    """alpha_tau is continuous: two true delays within one step give two trajectories."""
    kw = dict(t_final=20.0, h=0.01, x0=[1.0, 0.5], xdot0=[0.0, 0.0])
    runs = [simulate(TruePlant(sys1, 0.5, alpha_tau=a), _fixed_gains(), **kw)
            for a in (0.0137, 0.0138)]
    assert 1e-6 < np.max(np.abs(runs[0].x - runs[1].x)) < 1e-2


def test_save_run_writes_arrays_metrics_and_figures(tmp_path):
    import json

    from receptance.plots.simulation import FIGURES, save_run

    r = simulate_case(load_case("case4"), t_final=5.0)
    files = save_run(r, tmp_path / "out")
    names = {p.name for p in files}
    assert {"run.npz", "metrics.json"} | {f"{f}.png" for f in FIGURES} == names
    data = np.load(tmp_path / "out" / "run.npz")
    np.testing.assert_array_equal(data["x"], r.x)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert set(m) >= {"final_estimates", "estimate_errors", "time_to_2pct", "max_abs_x_last10",
                      "rms_x_last10", "diverged", "diverged_at"}


def test_true_plant_stacked_zoh_equals_each_scenario_bit_for_bit(sys1):
    import scipy.linalg as sla

    N = 2 * sys1.n
    for plant in (TruePlant(sys1, 1.0, alpha_M=[0.0, 0.05, -0.02], alpha_C=[0.0, 0.1, 0.0],
                            alpha_K=0.03),
                  TruePlant(sys1, 1.0, alpha_M=[0.0, 0.0, 0.01], alpha_K=[0.0, 0.1, 0.0])):
        Ad, Bd = plant.zoh(0.01, 3)
        for b in range(3):
            A, Bu = plant.continuous(b)  # the nominal system where every alpha is 0
            aug = np.zeros((N + Bu.shape[1],) * 2)
            aug[:N, :N], aug[:N, N:] = A, Bu
            E = sla.expm(aug * 0.01)
            np.testing.assert_array_equal(Ad[b], E[:N, :N])
            np.testing.assert_array_equal(Bd[b], E[:N, N:])
