"""Command-line interface: ``receptance cases | show | design ...``.

Errors in user input print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from receptance.errors import ReceptanceError

app = typer.Typer(
    name="receptance",
    help="Receptance-based vibration control with input delay and dead-zone compensation.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        help="Override a case key, e.g. --set plant.delay=2.5 (repeatable; TOML values).",
    ),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
CaseArg = Annotated[str, typer.Argument(help="Built-in case name (see 'cases') or a TOML path.")]


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def _guard(fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except ReceptanceError as exc:
        _fail(str(exc))


def _writing(fn: Callable[[], Any], path: Any, what: str) -> Any:
    """``fn()``, which writes ``what`` at ``path``; an unusable path is one error line."""
    try:
        return _guard(fn)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        where = exc.filename if exc.filename else path
        _fail(f"cannot write {what} at {path!s}: {reason} ({where}); give a writable path")


def _echo_json(data: Any) -> None:
    """One strict JSON object on stdout: no ``NaN``/``Infinity`` tokens (those are ``null``)."""
    from receptance.jsonable import jsonable

    typer.echo(json.dumps(jsonable(data), allow_nan=False))


def _fmt_c(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.6g}j"


def _matrix_str(a: np.ndarray) -> str:
    return "\n".join("[" + "  ".join(f"{v: .6g}" for v in row) + "]" for row in np.atleast_2d(a))


def _print_version(value: bool) -> None:
    if value:
        from receptance import __version__

        typer.echo(f"receptance {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[bool, typer.Option(
        "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
    )] = False,
) -> None:
    pass


@app.command()
def cases() -> None:
    """List the built-in cases."""
    from receptance.studies.cases import builtin_names, load_case

    for name in builtin_names():
        typer.echo(f"{name:8s} {load_case(name).description}")


@app.command()
def show(case: CaseArg, set_: SetOption = None) -> None:
    """Print a case's TOML (a starting point for your own case file)."""
    from receptance.studies.cases import builtin_names, builtin_text, load_case, to_toml

    def run() -> None:
        loaded = load_case(case, set_ or [])
        if case in builtin_names() and not set_:
            typer.echo(builtin_text(case), nl=False)
        else:
            typer.echo(to_toml(loaded.raw), nl=False)

    _guard(run)


@app.command()
def design(case: CaseArg, json_: JsonOption = False, set_: SetOption = None) -> None:
    """Design the feedback gains F, G of a case and check them."""
    from receptance.studies.cases import load_case
    from receptance.studies.design import design_case

    result = _guard(lambda: design_case(load_case(case, set_ or [])))
    if json_:
        _echo_json(result.to_dict())
        return
    d = result.design
    con = Console()
    con.print(f"[bold]{case}[/bold]: {d.method} design, {d.domain}"
              + (f" (Ts = {d.Ts} s)" if d.Ts else "")
              + (f", delay-aware (tau = {d.delay} s)" if d.delay else ""))
    if result.extras.get("design_model") == "plant.frf":
        con.print("designed from the model identified from plant.frf (poles below: that model)")
    con.print("F =\n" + _matrix_str(d.F))
    con.print("G =\n" + _matrix_str(d.G))
    con.print(f"condition number {d.condition_number:.3g}, solve residual {d.solve_residual:.2g}")
    table = Table(title="poles")
    table.add_column("open loop")
    table.add_column("closed loop (no delay)")
    if result.discrete_closed_loop_poles is not None:
        table.add_column("sampled closed loop, log(z)/Ts")
    ol, cl = result.open_loop_poles, result.closed_loop_poles
    dz = result.discrete_closed_loop_poles
    for k in range(ol.size):
        row = [_fmt_c(ol[k]), _fmt_c(cl[k])]
        if dz is not None:
            row.append(_fmt_c(np.log(complex(dz[k])) / d.Ts))
        table.add_row(*row)
    con.print(table)
    if result.delayed_roots:
        rt = Table(title="rightmost roots of the delayed loop without predictor")
        rt.add_column("root")
        rt.add_column("residual")
        for r in result.delayed_roots:
            rt.add_row(_fmt_c(r.s), f"{r.residual:.1e}")
        con.print(rt)
        worst = max(r.s.real for r in result.delayed_roots)
        verdict = "UNSTABLE" if worst > 0 else "stable"
        con.print(f"without a predictor the delayed loop is {verdict} (max Re = {worst:.4g})")
    filt = result.extras.get("predictor")
    if filt is not None:
        var = filt["domain"]
        con.print(
            f"FSP filter phi({var}) = ({_poly(filt['num'], var)}) / ({_poly(filt['den'], var)})"
        )
        res = filt.get("residuals", {})
        interp = res.get("interpolation", [])
        con.print(
            "  interpolation residuals "
            + (", ".join(f"{r:.1e}" for r in interp) if interp else "(none)")
            + f", steady-state residual {res.get('dc', float('nan')):.1e}"
        )


def _poly(coeffs: list[float], var: str) -> str:
    """Coefficients (highest power first) as ``a s^2 + b s + c``."""
    deg = len(coeffs) - 1
    terms = []
    for k, c in enumerate(coeffs):
        p = deg - k
        if c == 0:
            continue
        mono = "" if p == 0 else (var if p == 1 else f"{var}^{p}")
        mag = abs(c)
        text = f"{mag:.6g}" if (mag != 1 or p == 0) else ""
        body = f"{text} {mono}".strip()
        sign = "-" if c < 0 else "+"
        terms.append((sign, body))
    if not terms:
        return "0"
    first = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return " ".join([first] + [f"{sg} {b}" for sg, b in terms[1:]])


@app.command()
def analyze(
    case: CaseArg,
    json_: JsonOption = False,
    loop: Annotated[
        str | None,
        typer.Option(help="Loop to analyse: delay-free (eq. 2.39, the default), delayed, "
                     "sampled, predictor; with --actuator also auto (its default) and "
                     "continuous-predictor."),
    ] = None,
    plot: Annotated[
        str | None, typer.Option("--plot", help="Save the Nyquist and N(A) figure (PNG).")
    ] = None,
    actuator: Annotated[
        bool, typer.Option("--actuator", help="The case's whole actuator chain (dead zone, "
                           "[plant.saturation], [plant.backlash]; issue 14); --plot draws "
                           "its describing function.")
    ] = False,
    input_: Annotated[
        int, typer.Option("--input", help="With --actuator: the input whose chain (0-based).")
    ] = 0,
    set_: SetOption = None,
) -> None:
    """Predict dead-zone limit cycles by harmonic balance (Nyquist of L against -1/N(A))."""
    from receptance.studies.analysis import analyze_case
    from receptance.studies.cases import load_case

    loaded = _guard(lambda: load_case(case, set_ or []))
    if actuator:
        _analyze_actuator(case, loaded, loop or "auto", input_, plot, json_)
        return
    loop = loop or "delay-free"
    result = _guard(lambda: analyze_case(loaded, loop))
    if plot:
        from receptance.plots.deadzone import plot_limit_cycles

        _writing(lambda: plot_limit_cycles(result, path=plot,
                                           amplitude_unit=loaded.input_units[0]),
                 plot, "the --plot figure")
    data = result.to_dict()
    if json_:
        _echo_json(data)
        return
    con = Console()
    con.print(f"[bold]{case}[/bold]: {data['loop']} loop")
    cycles = data["limit_cycles"]
    if not cycles:
        con.print(f"no limit cycle predicted: {data.get('note', '')}")
    else:
        table = Table(title="predicted limit cycles of v")
        for col in ("omega [rad/s]", "amplitude", "N(A)", "crossing", "stable"):
            table.add_column(col)
        for c in cycles:
            table.add_row(
                f"{c['omega']:.5g}",
                f"{c['amplitude']:.5g}",
                f"{c['describing_function']:.5g}",
                _fmt_c(complex(*c["crossing"])),
                "yes" if c["stable"] else "no",
            )
        con.print(table)
        if data.get("note"):
            con.print(data["note"])
    if plot:
        con.print(f"wrote {plot}")


def _analyze_actuator(name: str, loaded: Any, loop: str, index: int, plot: str | None,
                      json_: bool) -> None:
    """``analyze --actuator``: the limit cycles of the case's actuator chain (issue 14)."""
    from receptance.studies.actuators import analyze_actuator, case_chain

    result = _guard(lambda: analyze_actuator(loaded, loop, index))
    chain = case_chain(loaded, input_index=index)
    if plot:
        from receptance.plots.actuators import plot_describing_functions
        from receptance.plots.style import DPI, finish

        def draw() -> None:
            fig = plot_describing_functions({f"input {index}": chain},
                                            title=f"{name}: actuator chain")
            finish(fig)
            fig.savefig(plot, dpi=DPI, format="png")

        _writing(draw, plot, "the --plot figure")
    data = {"case": loaded.name, "input": index, "chain": {
        k: getattr(chain, k) for k in ("dead_zone", "saturation", "backlash")}, **result.to_dict()}
    if json_:
        _echo_json(data)
        return
    con = Console()
    blocks = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in data["chain"].items()
                       if v is not None)
    con.print(f"[bold]{name}[/bold]: {data['loop']} loop, input {index}: {blocks}")
    if not data["limit_cycles"]:
        con.print("no limit cycle predicted")
    else:
        table = Table(title="predicted limit cycles of v (harmonic balance of the chain)")
        for col in ("omega [rad/s]", "amplitude", "bias", "N(A)", "stable"):
            table.add_column(col)
        for c in data["limit_cycles"]:
            table.add_row(f"{c['omega']:.5g}", f"{c['amplitude']:.5g}", f"{c['bias']:.5g}",
                          _fmt_c(complex(*c["N"])), "yes" if c["stable"] else "no")
        con.print(table)
    if plot:
        con.print(f"wrote {plot}")


@app.command()
def bode(
    case: CaseArg,
    out: Annotated[str, typer.Option(help="Folder for the figures.")] = "bode",
    json_: JsonOption = False,
    loop: Annotated[list[str] | None, typer.Option(
        "--loop", help="delay-free | delayed | predictor (repeatable; default: all the case has)."
    )] = None,
    figure: Annotated[list[str] | None, typer.Option(
        "--figure", help="receptance | open_loop | nyquist | sensitivity | filter (repeatable; "
        "default all)."
    )] = None,
    wmin: Annotated[float | None, typer.Option(help="Lowest frequency [rad/s].")] = None,
    wmax: Annotated[float | None, typer.Option(help="Highest frequency [rad/s].")] = None,
    points: Annotated[int, typer.Option(help="Log-spaced frequencies.")] = 1200,
    svg: Annotated[bool, typer.Option(help="Also write each figure as SVG.")] = False,
    set_: SetOption = None,
) -> None:
    """Bode diagrams: receptance H(jw), open loop L with and without delay and predictor,
    S and T, the predictor's filter; gain, phase and delay margins."""
    from pathlib import Path

    from receptance.studies.cases import load_case
    from receptance.studies.frequency import case_frequency

    loaded = _guard(lambda: load_case(case, set_ or []))
    if points < 10:
        _fail(f"--points must be at least 10, got {points}")
    view = _guard(lambda: case_frequency(loaded, loops=loop or None, lo=wmin, hi=wmax,
                                         points=points))
    from receptance.plots import bode as pb
    from receptance.plots.study import save_figure
    from receptance.plots.style import DPI

    kinds = list(figure or pb.FREQUENCY_FIGURES)
    unknown = [k for k in kinds if k not in pb.FREQUENCY_FIGURES]
    if unknown:
        _fail(f"unknown --figure {unknown[0]!r}; choose from {', '.join(pb.FREQUENCY_FIGURES)}")
    folder = Path(out)
    written: list[str] = []
    for kind in kinds:
        fig = pb.plot_case_frequency(view, kind)
        if fig is None:
            continue
        stem = folder / f"{loaded.name}_bode_{kind}"
        paths = _writing(lambda f=fig, st=stem: save_figure(
            f, st, formats=("png", "svg") if svg else ("png",), dpi=DPI), out, "the figures")
        written += [str(p) for p in paths]
    data = {**view.to_dict(), "files": written}
    if json_:
        _echo_json(data)
        return
    con = Console()
    w = data["omega_range_rad_s"]
    con.print(f"[bold]{loaded.name}[/bold]: {w[0]:.4g} to {w[1]:.4g} rad/s"
              + (f", sampled at Ts = {view.Ts:g} s" if view.Ts else ""))
    table = Table(title="margins of the loop at the plant input")
    for col in ("loop", "input", "closed loop", "GM [dB]", "PM [deg]", "DM [s]",
                "w_gc [rad/s]", "min |1+L|"):
        table.add_column(col.replace("[", r"\["), no_wrap=col == "loop")  # units, not markup
    for name, lv in view.loops.items():
        for i, m in enumerate(lv.margins):
            if lv.stable is False:  # the margins of an unstable loop measure nothing
                cells = ["-"] * 4 + [f"{m.stability_margin:.3g}"]
            else:
                cells = [f"{m.gain_margin_db:.3g}", f"{m.phase_margin:.4g}",
                         f"{m.delay_margin:.4g}", f"{m.gain_crossover:.4g}",
                         f"{m.stability_margin:.3g}"]
            table.add_row(name, str(i + 1), "stable" if lv.stable else "UNSTABLE", *cells)
    con.print(table)
    for note in view.notes:
        con.print(note, markup=False)
    if any(lv.stable is False for lv in view.loops.values()):
        con.print("-: an unstable closed loop has no margins (--json has the crossings)")
    for p in written:
        typer.echo(f"wrote {p}")  # whole, not wrapped at the console width


@app.command()
def sweep(
    case: CaseArg,
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", help="KEY=START:STOP:COUNT or KEY=V1,V2,... (repeatable)."),
    ] = None,
    random: Annotated[
        list[str] | None,
        typer.Option(
            "--random", help="KEY=uniform(a,b) | normal(mu,sigma) | choice(a,b,...) (repeatable)."
        ),
    ] = None,
    samples: Annotated[int | None, typer.Option(help="Random draws per grid point.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the random draws and noise.")] = 0,
    workers: Annotated[int, typer.Option(help="Local worker processes.")] = 1,
    scheduler: Annotated[
        str | None, typer.Option(help="Dask scheduler address, e.g. tcp://HOST:8786.")
    ] = None,
    dask_local: Annotated[
        int | None, typer.Option("--dask-local", help="Start a Dask LocalCluster of N workers.")
    ] = None,
    out: Annotated[str, typer.Option(help="CSV file the results stream to.")] = "sweep.csv",
    resume: Annotated[bool, typer.Option(help="Complete an interrupted sweep in --out.")] = False,
    evaluator: Annotated[
        str, typer.Option(help="simulate (full nonlinear loop) or theory (linear loop, exact).")
    ] = "simulate",
    plot: Annotated[
        str | None, typer.Option("--plot", help="Folder for maps/marginals/histograms (PNG).")
    ] = None,
    json_: JsonOption = False,
    set_: SetOption = None,
) -> None:
    """Robustness grid or Monte-Carlo sweep over any case keys (local processes or Dask)."""
    from receptance.studies.cases import load_case
    from receptance.studies.sweep.run import SweepAborted, run_sweep

    def aborted_exits_1(run: Callable[[], Any]) -> Any:
        try:  # a dead worker is no bad input: exit 1, the rows so far are kept
            return run()
        except SweepAborted as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None

    loaded = _guard(lambda: load_case(case, set_ or []))
    result = _guard(lambda: aborted_exits_1(
        lambda: run_sweep(
            loaded,
            grid=grid or [],
            random=random or [],
            samples=samples,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            dask_local=dask_local,
            out=out,
            resume=resume,
            progress=not json_,
            evaluator=evaluator,
        )
    ))
    summary = result.summary()
    paths = []
    if plot:
        from receptance.plots.sweep import sweep_figures

        paths, _ = _writing(lambda: sweep_figures(result, plot), plot, "the --plot figures")
    if json_:
        _echo_json(summary)
        return
    con = Console()
    info = result.info
    con.print(
        f"{len(result)} scenarios of {case} -> {out} "
        f"({info.get('elapsed_s', float('nan')):.3g} s, "
        f"{info.get('scenarios_per_s', float('nan')):.3g} scenarios/s)"
    )
    # the simulate evaluator counts stable, bounded, diverged; theory only stable
    con.print(", ".join(f"{k} {summary[k]}" for k in ("stable", "bounded", "diverged")
                        if k in summary))
    for key, ranges in summary.get("stable_ranges", {}).items():
        con.print(f"stable range of {key}: {_short(ranges)}")
    if len(result) <= 50:
        cols = ["scenario", *result.keys, "stable", "bounded", "diverged", "unstable_modes",
                "iae_x", "settling_time"]
        cols = [c for c in cols if c in result.table]
        table = Table()
        for c in cols:
            table.add_column(c.rsplit(".", 1)[-1])
        for i in range(len(result)):
            table.add_row(*(_short(result.table[c][i].item()) for c in cols))
        con.print(table)
    for p in paths:
        con.print(f"wrote {p}")


def _frf_band(text: str | None) -> tuple[float, float] | None:
    """``FMIN:FMAX`` [Hz] of ``receptance frf --band``."""
    if text is None:
        return None
    parts = text.split(":")
    try:
        lo, hi = (float(x) for x in parts)
    except ValueError:
        _fail(f"--band must be FMIN:FMAX in Hz (e.g. 10:990), got {text!r}")
    if not (0 <= lo < hi < float("inf")):
        _fail(f"--band must be FMIN:FMAX with 0 <= FMIN < FMAX, got {text!r}")
    return lo, hi


def _frf_matrix(text: str | None) -> np.ndarray | None:
    """``--B "1,0;0,1"``: rows separated by ``;``, entries by ``,``."""
    if text is None:
        return None
    try:
        rows = [[float(x) for x in r.split(",")] for r in text.split(";")]
        return np.array(rows, dtype=float)
    except ValueError:
        _fail(f"--B must be rows of numbers, entries split by ',' and rows by ';', got {text!r}")


@app.command()
def frf(
    path: Annotated[str, typer.Argument(help="Measured FRFs: .csv or .uff/.unv (dataset 58).")],
    n_modes: Annotated[
        int | None,
        typer.Option("--n-modes", min=1, help="Modes to keep (default: automatic)."),
    ] = None,
    band: Annotated[
        str | None,
        typer.Option("--band", help="FMIN:FMAX [Hz] of the lines used (default: all but 2 "
                     "at each edge)."),
    ] = None,
    weighting: Annotated[
        str, typer.Option("--weighting", help="pLSCF weight: channel (default), none, relative.")
    ] = "channel",
    max_order: Annotated[
        int | None,
        typer.Option("--max-order", min=2, help="Highest pLSCF order (default: from the peaks)."),
    ] = None,
    B: Annotated[
        str | None,
        typer.Option("--B", help="Input matrix, rows split by ';' (e.g. '1;0;0'): inputs that "
                     "are not point forces at measured DoFs."),
    ] = None,
    dofs: Annotated[
        str | None,
        typer.Option("--dofs", help="The DoFs measured, e.g. '1,3' (UFF: the model DoF of each "
                     "point in sorted node order); refused when they miss one the design needs."),
    ] = None,
    accept_poor_fit: Annotated[
        bool,
        typer.Option("--accept-poor-fit", help="Report a model that leaves more than 10 % of a "
                     "channel unexplained beside a real (overdamped) pole it cannot hold, "
                     "instead of refusing it."),
    ] = False,
    estimator: Annotated[
        str | None,
        typer.Option("--estimator", help="Time records only: H1 (default) or H2."),
    ] = None,
    nperseg: Annotated[
        int | None,
        typer.Option("--nperseg", min=16, help="Time records only: samples per segment "
                     "(line spacing fs/nperseg; default fs)."),
    ] = None,
    window: Annotated[
        str | None,
        typer.Option("--window", help="Time records only: hann (default), boxcar, ..."),
    ] = None,
    exponential: Annotated[
        float | None,
        typer.Option("--exponential", help="Time records of impacts: time constant [s] of an "
                     "exponential response window (with --window boxcar); the poles are "
                     "corrected for it."),
    ] = None,
    plot: Annotated[
        str | None,
        typer.Option("--plot", help="Folder for the fit and stabilisation figures (PNG)."),
    ] = None,
    json_: JsonOption = False,
) -> None:
    """Identify a modal model from measured FRFs or time records (pLSCF), report its poles."""
    from receptance.models.frf.identify import identify, read_frf

    f_band = _frf_band(band)
    Bm = _frf_matrix(B)
    kw: dict[str, Any] = {} if Bm is None else {"B": Bm}
    if dofs is not None:
        try:
            kw["dofs"] = [int(x) for x in dofs.split(",")]
        except ValueError:
            _fail(f"--dofs must be DoF numbers split by ',' (e.g. 1,3), got {dofs!r}")
    for key, value in (("estimator", estimator), ("nperseg", nperseg), ("window", window),
                       ("exponential", exponential)):
        if value is not None:
            kw[key] = value
    data = _guard(lambda: read_frf(path, **kw))
    fit = _guard(lambda: identify(data, n_modes=n_modes, band=f_band, weighting=weighting,
                                  max_order=max_order))
    model = fit.model
    written = []
    if plot:
        from pathlib import Path

        import matplotlib.pyplot as plt

        from receptance.plots.frf import plot_fit, plot_stabilisation

        folder = Path(plot)
        _writing(lambda: folder.mkdir(parents=True, exist_ok=True), plot, "the --plot folder")
        for name, fig in (("fit", plot_fit(fit)), ("stabilisation", plot_stabilisation(fit))):
            target = folder / f"{name}.png"
            _writing(lambda: fig.savefig(target, dpi=110), target, "a --plot figure")  # noqa: B023
            plt.close(fig)
            written.append(target)
    poor = fit.choices.get("poor_fit")
    if poor is not None and poor.get("real_poles") and not accept_poor_fit:
        where = ", ".join(f"{x:.4g}" for x in poor["real_poles"])
        _fail(
            f"the data hold a real (overdamped) pole near {where} 1/s, which the modal model "
            f"does not hold: it explains only {100 * (1 - poor['unexplained']):.3g} % of "
            f"channel {poor['channel']} ({100 * poor['unexplained']:.3g} % left); design from "
            "it only if that pole does not matter: pass --accept-poor-fit to report this model "
            "anyway (the fit figure: --plot)"
        )
    choices = fit.choices
    for warning in choices.get("warnings", []):
        typer.echo(f"warning: {warning}", err=True)
    if json_:
        poles = np.asarray(model.poles)
        _echo_json(
            {
                "poles": [[float(p.real), float(p.imag)] for p in poles],
                "freq_hz": [float(abs(p) / (2 * np.pi)) for p in poles],
                "damping_ratio": [float(-p.real / abs(p)) for p in poles],
                "n": model.n,
                "m": model.m,
                "B": np.asarray(model.B).tolist(),
                "fit_error": [float(e) for e in np.ravel(fit.fit_error)],
                "choices": {
                    k: v for k, v in choices.items() if k != "rejected"
                } | {
                    "rejected": [
                        {"pole": [r["pole"].real, r["pole"].imag],
                         "significance": r["significance"], "why": r["why"]}
                        for r in choices.get("rejected", [])
                    ]
                },
                "written": [str(t) for t in written],
            }
        )
        return
    typer.echo(repr(model))
    for lam in np.asarray(model.poles):
        wn = abs(lam)
        typer.echo(
            f"  {wn / (2 * np.pi):10.5f} Hz  zeta = {-lam.real / wn:.4g}  "
            f"lambda = {_fmt_c(lam)}"
        )
    if choices:
        typer.echo(
            f"band {choices['band_hz'][0]:.6g}..{choices['band_hz'][1]:.6g} Hz "
            f"({choices['lines']} lines, {choices['band_source']}); max order "
            f"{choices['max_order']} ({choices['max_order_source']}); weighting "
            f"{choices['weighting']}; {choices['candidates']} candidate(s), "
            f"{len(choices['rejected'])} rejected"
        )
    typer.echo(f"worst channel fit error {100 * float(np.max(fit.fit_error)):.3g} %")
    for target in written:
        typer.echo(f"wrote {target}")


@app.command()
def run(
    cases_: Annotated[
        list[str] | None,
        typer.Argument(metavar="CASE", help="Built-in names or TOML paths (default: all)."),
    ] = None,
    out: Annotated[str, typer.Option(help="Output folder.")] = "receptance-results",
    quick: Annotated[bool, typer.Option(help="Shorter horizons, for a fast look.")] = False,
    svg: Annotated[bool, typer.Option(help="Also write every figure as SVG.")] = False,
    beyond: Annotated[
        bool,
        typer.Option(help="Also the studies beyond the dissertation: delay robustness maps, "
                     "input disturbances, compensated saturation/backlash (minutes; not "
                     "with --quick)."),
    ] = False,
    set_: SetOption = None,
) -> None:
    """Run every study of the test cases (or your cases): figures, report.html, summary.json.

    Figures drawn before from the same input are copied (RECEPTANCE_FIGURE_CACHE=off: not)."""
    from receptance.pipeline import run_cases
    from receptance.studies.cases import builtin_names, load_case

    specs = _guard(lambda: [load_case(c, set_ or []) for c in (cases_ or builtin_names())])
    summary = _guard(
        lambda: run_cases(
            specs, out, quick=quick, progress=True,
            formats=("png", "svg") if svg else ("png",), beyond=beyond,
        )
    )
    for err in summary.errors:
        typer.echo(f"failed: {err}", err=True)
    typer.echo(summary.line())
    if summary.errors:  # the report is written, with the failed parts marked
        raise typer.Exit(1)


@app.command()
def simulate(
    case: CaseArg,
    json_: JsonOption = False,
    out: Annotated[
        str | None, typer.Option("--out", help="Folder for run.npz, metrics.json and PNG plots.")
    ] = None,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    engine: Annotated[
        str, typer.Option(help="auto | numpy | compiled: the loop compiled by numba or run "
                          "by Python, same numbers (docs/closed-loop.md).")
    ] = "auto",
    set_: SetOption = None,
) -> None:
    """Simulate a case's closed loop (true plant, delay, dead zone, noise, controller)."""
    from receptance.studies.build import simulate_case
    from receptance.studies.cases import load_case

    loaded = _guard(lambda: load_case(case, set_ or []))
    result = _guard(lambda: simulate_case(loaded, progress=progress and not json_,
                                          engine=engine))
    metrics = result.metrics()
    written = []
    if out:
        from receptance.plots.simulation import save_run

        written = _writing(
            lambda: save_run(
                result, out, dof_units=loaded.dof_units, input_units=loaded.input_units
            ), out, "the --out files"
        )
    if json_:
        _echo_json(metrics)
        return
    con = Console()
    table = Table(title=f"{case}: closed-loop metrics")
    table.add_column("metric")
    table.add_column("value")
    for key, value in metrics.items():
        table.add_row(key, _short(value))
    con.print(table)
    kernel = result.info.get("kernel")
    con.print(f"engine: {result.info['engine']}" + (f" ({kernel} loop)" if kernel else "")
              + ("; its compiled loop is being built in the background for the next run"
                 if result.info.get("compiling") else ""))
    if written:
        con.print(f"wrote {len(written)} files to {out}")



@app.command()
def export(
    case: CaseArg,
    format_: Annotated[str, typer.Option("--format", help="c | json | mat")] = "c",
    out: Annotated[str, typer.Option("--out", help="Folder for the files.")] = "export",
    name: Annotated[str, typer.Option(help="File stem and C prefix.")] = "ctrl",
    precision: Annotated[str, typer.Option(help="C: double | float.")] = "double",
    set_: SetOption = None,
) -> None:
    """Export a case's controller as it runs in the loop: C99, JSON or MAT (docs/export.md)."""
    from receptance.studies.build import export_case
    from receptance.studies.cases import load_case

    loaded = _guard(lambda: load_case(case, set_ or []))
    paths = _guard(lambda: export_case(loaded, out, format_, name=name, precision=precision))
    for p in paths:
        typer.echo(str(p))
    if format_ == "c":
        from receptance.control.export import header_sizes

        sz = header_sizes(paths[0])
        typer.echo(f"state: {sz['state']} {precision}s = {sz['state_bytes']} bytes "
                   "(parameters are const)")

def _short(value: Any) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k}: {_short(v)}" for k, v in value.items())
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


try:  # typer >= 0.22 parses with its own copy of click
    from typer._click.exceptions import NoArgsIsHelpError as _NoArgs
    from typer._click.exceptions import UsageError as _Usage
except ImportError:  # pragma: no cover
    from click.exceptions import NoArgsIsHelpError as _NoArgs
    from click.exceptions import UsageError as _Usage


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: no tracebacks, exit 2 on bad input."""
    from receptance.simulation import background

    background.defer_until_exit()  # loops compiled for the next run after this one ends
    try:  # the parser's usage errors print a usage block: here they are one line too
        code = app(args=argv, prog_name="receptance", standalone_mode=False)
        if isinstance(code, int) and code:
            sys.exit(code)
    except _NoArgs as exc:  # bare `receptance`: the help, as before
        typer.echo(exc.ctx.get_help() if exc.ctx is not None else str(exc))
        sys.exit(0)
    except _Usage as exc:
        path = exc.ctx.command_path if exc.ctx is not None else "receptance"
        typer.echo(f"error: {' '.join(exc.format_message().split())} (see {path} --help)",
                   err=True)
        sys.exit(2)
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        sys.exit(1)
    except ReceptanceError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except (KeyboardInterrupt, SystemExit):
        raise
    except MemoryError as exc:  # an estimate missed it: still the input's size, not a bug
        what = str(exc) or "an array too large"
        typer.echo(f"error: not enough memory ({what}); make the problem smaller: a shorter "
                   "delay or t_final, a longer step, fewer scenarios", err=True)
        sys.exit(2)
    except Exception as exc:  # last resort: no traceback at the CLI
        typer.echo(f"internal error: {type(exc).__name__}: {exc} (please report)", err=True)
        sys.exit(1)


if __name__ == "__main__":  # pragma: no cover
    main()
