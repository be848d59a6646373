"""SecondOrderSystem <-> python-control (issue 16, item 5)."""

import control
import numpy as np
import pytest

from receptance import ModelError, SecondOrderSystem
from receptance.control.assign import full_assignment, partial_assignment
from receptance.studies.cases.loader import builtin_text, tomllib

CASES = ["case1", "case2", "case3", "case4"]
S_POINTS = np.array([0.3j, 1.7 + 2.0j, -0.5 + 11.0j, 4.0])


def toml_system(name: str) -> SecondOrderSystem:
    """The plant exactly as the case file prints it."""
    plant = tomllib.loads(builtin_text(name))["plant"]
    return SecondOrderSystem(plant["M"], plant["C"], plant["K"], plant["B"])


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1e-300, float(np.max(np.abs(b)))))


def assert_same_partial_gains(sys: SecondOrderSystem, back: SecondOrderSystem):
    """Moving ``sys``'s first pole designs the same gains on ``back`` (1e-12); the design
    on ``back`` and the target."""
    lam = sys.poles[0]
    target = 1.3 * lam - 0.2 * abs(lam)
    d_true = partial_assignment(sys, [lam], [target])
    d_back = partial_assignment(back, [lam], [target])
    assert rel(d_back.F, d_true.F) <= 1e-12
    assert rel(d_back.G, d_true.G) <= 1e-12
    return d_back, target


@pytest.mark.parametrize("name", CASES)
def test_round_trip_recovers_case_matrices(name):
    sys = toml_system(name)
    back = SecondOrderSystem.from_control(sys.to_control(), M=sys.M)
    for got, want in ((back.M, sys.M), (back.C, sys.C), (back.K, sys.K), (back.B, sys.B)):
        assert rel(got, want) <= 1e-12
    assert rel(back.receptance(S_POINTS), sys.receptance(S_POINTS)) <= 1e-12
    assert_same_partial_gains(sys, back)


@pytest.mark.parametrize("name", CASES)
def test_identity_mass_keeps_input_map_poles_and_gains(name):
    sys = toml_system(name)
    back = SecondOrderSystem.from_control(sys.to_control())
    assert np.array_equal(back.M, np.eye(sys.n))
    # H(s) B, the poles and H(s) M are those of the true system
    assert rel(back.receptance_input(S_POINTS), sys.receptance_input(S_POINTS)) <= 1e-12
    assert rel(back.receptance(S_POINTS), sys.receptance(S_POINTS) @ sys.M) <= 1e-11
    assert rel(np.sort_complex(back.poles), np.sort_complex(sys.poles)) <= 1e-10
    # the designed gains do not depend on M
    d_back, target = assert_same_partial_gains(sys, back)
    cl = back.closed_loop(d_back.F, d_back.G)
    assert np.min(np.abs(cl.poles - target)) <= 1e-8 * abs(target)


def test_other_realisations_with_displacement_outputs():
    sys = toml_system("case4")
    n = sys.n
    A, Bs = sys.first_order()
    rng = np.random.default_rng(3)
    T = rng.normal(size=(2 * n, 2 * n)) + 3 * np.eye(2 * n)
    Ti = np.linalg.inv(T)
    Cx = np.hstack([np.eye(n), np.zeros((n, n))])
    # z = T xi, outputs the displacements x = Cx T^-1 z
    ss = control.ss(T @ A @ Ti, T @ Bs, Cx @ Ti, np.zeros((n, sys.m)))
    back = SecondOrderSystem.from_control(ss, M=sys.M)
    for got, want in ((back.C, sys.C), (back.K, sys.K), (back.B, sys.B)):
        assert rel(got, want) <= 1e-9
    # 2n outputs [x; x'] from the same transformed state
    ss2 = control.ss(T @ A @ Ti, T @ Bs, Ti, np.zeros((2 * n, sys.m)))
    back2 = SecondOrderSystem.from_control(ss2, M=sys.M)
    assert rel(back2.K, sys.K) <= 1e-9
    assert rel(back2.receptance(S_POINTS), sys.receptance(S_POINTS)) <= 1e-9


def test_interleaved_state():
    sys = toml_system("case4")
    n = sys.n
    A, Bs = sys.first_order()
    order = [i // 2 + (i % 2) * n for i in range(2 * n)]  # x1, x1', x2, x2', ...
    ss = control.ss(A[np.ix_(order, order)], Bs[order], np.eye(2 * n), np.zeros((2 * n, sys.m)))
    back = SecondOrderSystem.from_control(ss, M=sys.M)
    for got, want in ((back.C, sys.C), (back.K, sys.K), (back.B, sys.B)):
        assert rel(got, want) <= 1e-12


def test_siso_transfer_function():
    m, c, k = 2.0, 0.4, 50.0
    back = SecondOrderSystem.from_control(control.tf([3.0], [m, c, k]), M=[[m]])
    assert back.C[0, 0] == pytest.approx(c, rel=1e-12)
    assert back.K[0, 0] == pytest.approx(k, rel=1e-12)
    assert back.B[0, 0] == pytest.approx(3.0, rel=1e-12)


def test_mimo_transfer_function_realised_or_refused():
    sys = toml_system("case2")  # 2 DoFs, 2 inputs
    # H(s) B as a transfer-function matrix from the state space with displacement outputs
    A, Bs = sys.first_order()
    Cx = np.hstack([np.eye(2), np.zeros((2, 2))])
    tf = control.ss2tf(control.ss(A, Bs, Cx, np.zeros((2, 2))))
    try:
        back = SecondOrderSystem.from_control(tf, M=sys.M)
    except ModelError as exc:  # python-control realises a MIMO tf only with Slycot
        assert "StateSpace" in str(exc)
    else:
        assert rel(back.receptance_input(S_POINTS), sys.receptance_input(S_POINTS)) <= 1e-8


def test_full_assignment_same_gains():
    sys = toml_system("case4")
    back = SecondOrderSystem.from_control(sys.to_control(), M=sys.M)
    targets = [-1 + 1j, -1 - 1j, -2 + 2j, -2 - 2j, -3, -4]
    assert len(targets) == 2 * sys.n
    a, b = full_assignment(sys, targets), full_assignment(back, targets)
    assert rel(b.F, a.F) <= 1e-12 and rel(b.G, a.G) <= 1e-12


@pytest.mark.parametrize(
    "bad, words",
    [
        ("not a system", "expected a python-control"),
        (control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), "1 states"),
        (control.ss(np.diag([-1.0, -2.0]), [[1.0], [1.0]], np.eye(2), np.zeros((2, 1))),
         "not of second-order form"),
        (control.ss([[0.0, 1.0], [-4.0, -0.1]], [[1.0], [1.0]], np.eye(2), np.zeros((2, 1))),
         "acts on the displacement"),
        (control.ss([[0.0, 1.0], [-4.0, -0.1]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)), 0.1),
         "discrete-time"),
        # one unobservable state: [C; C A] does not give [x; x']
        (control.ss(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]]),
         "do not determine the state"),
    ],
)
def test_refused_with_what_to_pass(bad, words):
    with pytest.raises(ModelError, match=words):
        SecondOrderSystem.from_control(bad)


def test_wrong_mass_shape_refused():
    sys = toml_system("case1")
    with pytest.raises(ModelError, match="M has shape"):
        SecondOrderSystem.from_control(sys.to_control(), M=np.eye(3))


@pytest.mark.parametrize("make", [lambda s: s.to_control(), lambda s: control.tf([1.0], [1, 1, 3])])
def test_design_functions_say_to_convert(make):
    sys = toml_system("case1")
    with pytest.raises(ModelError, match="SecondOrderSystem.from_control"):
        partial_assignment(make(sys), [1j], [-1 + 1j])
    with pytest.raises(ModelError, match="SecondOrderSystem.from_control"):
        full_assignment(make(sys), [-1 + 1j, -1 - 1j, -2, -3])
