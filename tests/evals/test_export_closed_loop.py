"""The exported C controller closes each test case's loop, command for command, bit for bit.

The C of each case is compiled with the system compiler, loaded with ctypes and called back
by the simulation loop (true plant, delay, dead zone) over the case's whole horizon; every
recorded command ``u_hat`` equals the one of the Python controller's run.
"""

import shutil

import numpy as np
import pytest

from receptance.control.export import CController, compile_c
from receptance.models.frf.identify import synthetic_frf, write_frf_csv
from receptance.simulation.simulate import simulate
from receptance.studies.build import build_controller, build_plant, export_case
from receptance.studies.cases import builtin_text, load_case

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


class CLoop:
    """The C controller as the loop's controller object (one scenario)."""

    def __init__(self, c, like):
        self.c = c
        self.Ts, self.dt, self.ratio = like.Ts, like.dt, like.ratio
        self.needs_ubar = like.needs_ubar
        self.excitation = None  # in the C table
        self.v = np.zeros((1, like.m))
        self.predicted_state = (np.zeros((1, like.n)), np.zeros((1, like.n)))
        self.estimates = None
        self.omega = None

    def reset(self, batch):
        assert batch == 1
        self.c.reset()

    def step(self, x, xdot, ubar=None):
        return self.c.step(x, xdot, ubar)[None]


def _closed_loop(case, tmp_path):
    s = case.simulation
    ctl = build_controller(case)
    paths = export_case(case, tmp_path, "c")
    c = CController(paths[0], compile_c(paths[1]))
    kw = dict(t_final=s.t_final, h=s.step, x0=s.x0, xdot0=s.xdot0,
              record_every=ctl.dt)  # every command
    py = simulate(build_plant(case), ctl, engine="compiled", **kw)
    cc = simulate(build_plant(case), CLoop(c, ctl), **kw)
    assert cc.info["kernel"] == "interpreted"  # the loop called the C back
    np.testing.assert_array_equal(cc.u_hat, py.u_hat)
    np.testing.assert_array_equal(cc.x, py.x)
    assert np.max(np.abs(py.u_hat)) > 1e-3
    return py


@pytest.mark.parametrize("name", ["case1", "case2", "case3", "case4"])
def test_exported_c_closes_the_loop_of_each_test_case(tmp_path, name):
    py = _closed_loop(load_case(name), tmp_path)
    if name == "case2":
        assert py.u_hat.shape[2] == 2  # two inputs


def test_exported_c_of_a_case_designed_from_a_measured_frf(tmp_path):
    true = load_case("case3").system
    write_frf_csv(synthetic_frf(true, 0.2, 10.0, 0.005, noise=0.01, seed=3), tmp_path / "h.csv")
    text = builtin_text("case3").replace("delay = 0.1\n", 'delay = 0.1\nfrf = "h.csv"\n')
    text = text.replace("t_final = 60.0", "t_final = 20.0")
    (tmp_path / "measured.toml").write_text(text)
    case = load_case(tmp_path / "measured.toml")
    assert case.measured_model is not None
    _closed_loop(case, tmp_path)


class PipeLoop(CLoop):
    """The exported main.c example as a process: measurements in, commands out, by pipe."""

    def __init__(self, proc, like):
        super().__init__(None, like)
        self.proc = proc

    def reset(self, batch):
        self.proc.stdin.write("reset\n")

    def step(self, x, xdot, ubar=None):
        values = [*np.ravel(x), *np.ravel(xdot)]
        if self.needs_ubar:
            values += list(np.ravel(ubar))
        self.proc.stdin.write(" ".join(f"{v:.17g}" for v in values) + "\n")
        self.proc.stdin.flush()
        return np.array([[float(v) for v in self.proc.stdout.readline().split()]])


def test_exported_main_example_closes_a_loop_through_a_pipe(tmp_path):
    import subprocess

    from receptance.control.export import CC_FLAGS

    case = load_case("case1", ["simulation.t_final=60.0"])
    s = case.simulation
    export_case(case, tmp_path, "c")
    # the documented build line
    subprocess.run(["cc", *CC_FLAGS, "ctrl.c", "ctrl_main.c", "-o", "ctrl"], cwd=tmp_path,
                   check=True)
    ctl = build_controller(case)
    kw = dict(t_final=s.t_final, h=s.step, x0=s.x0, xdot0=s.xdot0, record_every=ctl.dt)
    py = simulate(build_plant(case), ctl, engine="compiled", **kw)
    with subprocess.Popen([str(tmp_path / "ctrl")], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, text=True, bufsize=1) as proc:
        piped = simulate(build_plant(case), PipeLoop(proc, ctl), **kw)
        proc.stdin.close()
        assert proc.wait(timeout=10) == 0
    np.testing.assert_array_equal(piped.u_hat, py.u_hat)  # %.17g: doubles pass exactly
    assert np.max(np.abs(py.u_hat)) > 1e-3
