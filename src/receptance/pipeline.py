"""What ``receptance run`` does: every study of every case, figures, ``report.html`` and
``summary.json`` in one folder (:func:`run_cases`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import multiprocessing
import os
import pickle
import re
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from receptance.errors import CaseFileError, ReceptanceError
from receptance.jsonable import jsonable
from receptance.plots import store
from receptance.plots import study as ps
from receptance.report import (
    FigureRef,
    Section,
    Table,
    agreement_mark,
    errata_codes,
    printed_agreement,
    write_report,
)
from receptance.simulation.simulate import NoiseSpec
from receptance.studies.cases import Case, builtin_names
from receptance.studies.catalogue import (
    as_case,
    derive_case,
    figure_stem,
    get_study,
    studies_for,
)
from receptance.studies.frequency import case_frequency
from receptance.studies.printed import compare_printed
from receptance.studies.runner import FigureFile, StudyResult, run_study
from receptance.studies.summary import case_summary
from receptance.studies.units import case_units, is_builtin

__all__ = [
    "CaseRun",
    "RunSummary",
    "draw_study",
    "figure_workers",
    "metric_units",
    "run_cases",
]


# ---------------------------------------------------------------------- figures
def figure_workers() -> int:
    """Processes that draw the figures of ``receptance run``.

    Returns
    -------
    int
        ``$RECEPTANCE_FIGURE_WORKERS`` when set, else the CPUs this process may use (at
        most 4); 1 draws the figures in the calling process.

    Raises
    ------
    CaseFileError
        ``$RECEPTANCE_FIGURE_WORKERS`` is not a whole number.
    """
    env = os.environ.get("RECEPTANCE_FIGURE_WORKERS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise CaseFileError(
                f"RECEPTANCE_FIGURE_WORKERS must be a whole number, got {env!r}") from None
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(4, cpus))


def _draw_job(case: Case, result: StudyResult, out_dir: Path,
              formats: tuple[str, ...]) -> list[FigureFile] | str:
    """The figure files of a study, or why they could not be drawn (a worker's result: a
    message pickles where some exceptions would not)."""
    try:
        return draw_study(case, result, out_dir, formats)
    except Exception as exc:  # noqa: BLE001 - reported by run_cases; the other studies run
        return _why(exc)


def _worker_start() -> None:
    """A drawing worker leaves Ctrl-C to the run (which stops it): no traceback from it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _draw_pickled(job: bytes) -> list[FigureFile] | str:
    return _draw_job(*pickle.loads(job))


class _Drawing:
    """Draws the studies' figures while the next studies simulate.

    With ``workers > 1`` and ``fork`` available, in that many forked worker processes (they
    start with what this process imported, patched and compiled; a study's result travels
    pickled); otherwise in this process, at once. :meth:`submit` returns a callable that
    gives :func:`_draw_job`'s answer.
    """

    def __init__(self, workers: int) -> None:
        self.pool: ProcessPoolExecutor | None = None
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            try:
                self.pool = ProcessPoolExecutor(workers,
                                                mp_context=multiprocessing.get_context("fork"),
                                                initializer=_worker_start)
                self.pool.submit(int).result()  # fork now, before any other thread starts
            except OSError:  # no processes to be had: draw here
                self.close()

    def submit(self, case: Case, result: StudyResult, out_dir: Path,
               formats: tuple[str, ...]) -> Callable[[], list[FigureFile] | str]:
        if self.pool is None:
            files = _draw_job(case, result, out_dir, formats)
            return lambda: files
        try:
            job = pickle.dumps((case, result, out_dir, formats), pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError):  # holds a closure: draw here
            files = _draw_job(case, result, out_dir, formats)
            return lambda: files
        future = self.pool.submit(_draw_pickled, job)

        def worker_files() -> list[FigureFile] | str:
            try:
                return future.result()
            except Exception:  # noqa: BLE001 - a worker lost: draw it here
                return _draw_job(case, result, out_dir, formats)

        return worker_files

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)
            self.pool = None


def _noise_signals(case: Case, horizon: float) -> tuple[np.ndarray, np.ndarray]:

    nz = case.simulation.noise
    if nz is None:
        raise CaseFileError(f"case {case.name!r}: a noise figure needs [simulation.noise]")
    T = float(nz.sample_time)
    count = int(np.floor(horizon / T + 1e-9)) + 1
    spec = NoiseSpec(nz.power, T, np.int64(nz.seed))
    return np.arange(count) * T, spec.samples(count, 2 * case.n, 1)[:, 0, :]


#: folder (inside a case's figure folder) holding each figure's input digest
_KEYS = ".figure-inputs"


@functools.lru_cache(maxsize=1)
def _code_digest() -> bytes:
    """A digest of the code that draws: every source file of the package, the versions of
    numpy and matplotlib and matplotlib's settings (any change redraws every figure)."""
    import matplotlib

    root = Path(__file__).resolve().parent
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{np.__version__} {matplotlib.__version__} {sys.version}".encode())
    # the settings a matplotlibrc may change (fonts, colours) where the style leaves them
    h.update(repr(sorted((k, str(v)) for k, v in matplotlib.rcParams.items())).encode())
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.digest()


def _feed(h: Any, value: Any) -> None:
    """Hash ``value`` exactly: arrays by their bytes, dataclasses field by field."""
    if isinstance(value, np.ndarray):
        h.update(f"a{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(type(value).__qualname__.encode())
        for f in dataclasses.fields(value):
            if not f.compare:  # a cache, not an input
                continue
            h.update(f.name.encode())
            _feed(h, getattr(value, f.name))
    elif isinstance(value, dict):
        h.update(b"{")
        for k in sorted(value, key=repr):
            _feed(h, k)
            _feed(h, value[k])
        h.update(b"}")
    elif isinstance(value, (list, tuple)):
        h.update(f"[{len(value)}".encode())
        for v in value:
            _feed(h, v)
    else:
        with np.printoptions(threshold=sys.maxsize, precision=17):
            h.update(f"{type(value).__qualname__}:{value!r}".encode())


def _figure_digest(case: Case, study: Any, spec: Any, inputs: Any,
                   formats: tuple[str, ...]) -> str:
    """What a figure file is drawn from: the code, the case, the study's figure spec and
    changes, the drawer's input (every array of every result) and the formats."""
    h = hashlib.blake2b(_code_digest(), digest_size=20)
    _feed(h, (case, study.changes, spec, formats))
    _feed(h, dataclasses.replace(inputs, analyses={}, noise=None, frequency=None, actuator=None))
    for name, a in sorted(inputs.analyses.items()):
        h.update(name.encode())
        h.update(json.dumps(jsonable(a.to_dict()), sort_keys=True).encode())
    return h.hexdigest()


def _redraw() -> bool:
    return os.environ.get("RECEPTANCE_REDRAW", "").strip() not in ("", "0")


def draw_study(case: Case, result: StudyResult, out_dir: Path,
               formats: tuple[str, ...] = ("png",)) -> list[FigureFile]:
    """Draw the figures of a study run into ``out_dir``; set ``result.figures``.

    Each file has a descriptive name (:func:`~receptance.studies.catalogue.figure_stem`,
    ``initial_estimates_velocities.png``) and, for a figure of the dissertation, its number
    as an alias (``fig4_07.png``, the same file). Titles say things in words; a study that
    compares with works of the dissertation's bibliography cites them in the caption.

    Each ``FigureSpec.kind`` of the study is drawn by the drawer registered for it in
    :data:`receptance.plots.study.FIGURE_KINDS`. A figure whose files are there from an
    earlier run, drawn from the same input (the same code, case, figure and every number of
    the results it shows: a digest kept in ``out_dir/.figure-inputs``), is not drawn again;
    one drawn from the same input into another folder is copied from the figure store
    (:mod:`receptance.plots.store`). ``RECEPTANCE_REDRAW=1`` draws every figure.

    Parameters
    ----------
    case : Case
    result : StudyResult
        From :func:`~receptance.studies.runner.run_study`.
    out_dir : Path
        Folder of the figure files (created).
    formats : tuple of str
        File formats (``"png"``, ``"svg"``, ``"pdf"``); the first is the one referenced.

    Returns
    -------
    list of FigureFile

    Raises
    ------
    ValueError
        A figure kind no drawer is registered for (the message lists the known kinds).
    """
    study = get_study(case, result.name)
    runs, analyses = result.scenarios, result.analyses
    # look every kind up before drawing anything: an unknown kind fails at once
    kinds = [ps.get_figure_kind(spec.kind) for spec in study.figures]
    units = case_units(case)
    files: list[FigureFile] = []
    views: list[Any] = []

    def frequency() -> Any:  # the case's frequency views, computed once if drawn
        if not views:
            views.append(case_frequency(case))
        return views[0]

    chains: list[Any] = []

    def actuator() -> Any:  # the harmonic balance of the study's actuator chain (issue 14)
        if not chains:
            from receptance.studies.actuators import analyze_actuator, case_chain

            c = derive_case(case, study.changes)
            chains.append({"prediction": analyze_actuator(c), "chain": case_chain(c),
                           "input": 0})
        return chains[0]

    for spec, kind in zip(study.figures, kinds, strict=True):
        chosen = range(len(runs)) if spec.scenarios is None else spec.scenarios
        sel = [runs[k] for k in chosen]
        results = [r.result for r in sel]
        labels = [r.label for r in sel]
        head = f"Fig. {spec.figure}" if spec.figure else "Extra"
        title = f"{case.name} - {head}: {study.title}"  # in words; the caption cites

        def noise(results: list[Any] = results) -> tuple[np.ndarray, np.ndarray]:
            return _noise_signals(derive_case(case, study.changes), float(results[0].t[-1]))

        inputs = ps.FigureInput(
            kind=spec.kind, results=results, labels=labels, title=title, units=units,
            layout=spec.layout, analyses=dict(analyses or {}), noise=noise,
            frequency=frequency, actuator=actuator)
        stem = figure_stem(study, spec)  # descriptive; the figure's number as an alias
        aliases = (spec.key,) if stem != spec.key else ()
        paths = [out_dir / f"{stem}.{fmt}" for fmt in formats]
        key_file = out_dir / _KEYS / f"{stem}.key"
        digest = _figure_digest(case, study, spec, inputs, formats)
        wanted = paths + [out_dir / f"{a}.{fmt}" for a in aliases for fmt in formats]
        try:
            kept = (not _redraw() and key_file.read_text(encoding="utf-8") == digest
                    and all(p.is_file() for p in wanted))
        except OSError:
            kept = False
        if not kept:
            key_file.unlink(missing_ok=True)
            out_dir.mkdir(parents=True, exist_ok=True)
            if not _redraw() and store.fetch(digest, paths):  # drawn before, elsewhere
                ps.alias_files(paths, aliases)
            else:
                fig = kind.draw(inputs)
                if fig is None:
                    continue
                paths = ps.save_figure(fig, out_dir / stem, formats=formats, aliases=aliases)
                store.keep(digest, paths)
            key_file.parent.mkdir(parents=True, exist_ok=True)
            key_file.write_text(digest, encoding="utf-8")
        what = "; ".join(labels) if kind.labels_in_caption else ""
        caption = f"{head} ({case.name}, our run): {study.title}" + (f" - {what}" if what else "")
        if spec.caption:
            caption += f" ({spec.caption})"
        if study.citation():
            caption += f". {study.citation()}"
        files.append(FigureFile(paths[0], spec.figure, caption, spec.key))
    result.figures = files
    return files


@dataclass
class CaseRun:
    """One case of :func:`run_cases`: its summary, studies and errors."""

    name: str
    folder: str
    summary: dict[str, Any]
    studies: dict[str, StudyResult]
    errors: list[str]


@dataclass
class RunSummary:
    """What :func:`run_cases` wrote.

    Attributes
    ----------
    out_dir, report, summary : Path
        The folder, its ``report.html`` and ``summary.json``.
    figures : list of Path
        Every figure file written.
    cases : list of CaseRun
    wall_time : float
        Seconds for the whole run.
    quick : bool
    errors : list of str
        Studies that could not run (``"case: study: message"``) and parts of a case's
        summary that could not be computed (``"case: summary: part: message"``); empty when
        all ran. The report and ``summary.json`` are written either way, each failed part
        marked; ``receptance run`` then exits with status 1.
    """

    out_dir: Path
    report: Path
    summary: Path
    figures: list[Path]
    cases: list[CaseRun]
    wall_time: float
    quick: bool
    errors: list[str]

    @property
    def studies(self) -> int:
        """Number of studies run."""
        return sum(len(c.studies) for c in self.cases)

    def line(self) -> str:
        """The closing line of ``receptance run``; with built-in cases, how many printed
        values agree (counted from the rows of the report's printed-vs-computed tables)."""
        errs = f", {len(self.errors)} failed" if self.errors else ""
        rows = [r for c in self.cases for r in c.summary.get("printed_vs_computed") or []]
        printed = f"; {printed_agreement(rows).line()}" if rows else ""
        return (f"{len(self.cases)} case(s), {self.studies} studies{errs}, "
                f"{len(self.figures)} figures in {self.wall_time:.1f} s"
                f"{' (quick)' if self.quick else ''}{printed}; report: {self.report}")


def metric_units(case: Case) -> dict[str, str]:
    """The unit of every metric ``summary.json`` holds for ``case`` (its ``units`` entry).

    Parameters
    ----------
    case : Case
        A built-in case (its own units), an SI case (m, N) or one whose ``plant.units`` is
        free text (then the displacement and force units are that text's).

    Returns
    -------
    dict of str to str
        Keys are the metric names of :meth:`receptance.simulation.result.Result.metrics`
        and the studies' times; ``x`` is a displacement, ``v`` a force (or torque) unit.
        Where the DOFs differ in unit (Test case IV: in and rad), the maxima over DOFs say
        so instead of naming one unit.
    """
    u = case_units(case)
    dofs = list(dict.fromkeys(d for d in u.dof if d))
    if len(dofs) == 1 and all(u.dof):
        x = dofs[0]
    elif dofs:
        x = f"per DOF ({', '.join(u.dof)}): a maximum over DOFs of mixed units"
    else:
        x = u.note or "the case's displacement unit"
    v = u.control or u.note or "the case's force unit"
    return {
        "max_abs_x_last10": x, "rms_x_last10": x, "peak_abs_x": x,
        "control_effort": f"({v})^2 s",
        "final_estimates": v, "estimate_errors": v, "true_right": v, "true_left": v,
        "v_oscillation.amplitude": v, "v_oscillation.mean": v, "v_oscillation.omega": "rad/s",
        "time_to_2pct": "s", "settling_time_5pct": "s", "diverged_at": "s", "t_final": "s",
        "horizon": "s", "wall_time_s": "s", "delay_steps": "base steps h",
    }


def _folder(name: str, taken: set[str]) -> str:

    base = re.sub(r"[^A-Za-z0-9_.-]", "_", name).strip(".") or "case"
    out, k = base, 2
    while out in taken:
        out, k = f"{base}-{k}", k + 1
    taken.add(out)
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float, np.floating, np.integer)):
        return f"{float(v):.4g}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + " ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _mat(a: Any) -> str:
    a = np.atleast_2d(np.asarray(a, dtype=float))
    return "[" + "; ".join(" ".join(f"{x:.6g}" for x in row) for row in a) + "]"


def _cplx(pairs: Any) -> str:
    out = []
    for re_, im_ in pairs:
        tiny = 1e-12 * max(1.0, abs(complex(re_, im_)))
        re_ = 0.0 if abs(re_) < tiny else re_
        out.append(f"{re_:.6g}" if abs(im_) < tiny else f"{re_:.6g}{im_:+.6g}j")
    return ", ".join(out)


def _case_tables(summary: dict[str, Any]) -> list[Any]:

    md = summary["model"]
    dz = md["dead_zone"]
    rows = [["source", md.get("source", "plant (M, C, K, B)")],
            ["M", _mat(md["M"])], ["C", _mat(md["C"])], ["K", _mat(md["K"])],
            ["B", _mat(md["B"])], ["input delay tau [s]", md["delay"]], ["units", md["units"]]]
    true = md.get("true_plant")
    if true is not None:  # plant.frf beside M, C, K: the simulated plant differs
        rows += [[f"true plant {k} (simulated; not seen by the controller)", _mat(true[k])]
                 for k in ("M", "C", "K", "B")]
    rows.append(["true dead zone b_r / b_l (magnitudes)",
                 "none" if dz is None else f"{_fmt(dz['right'])} / {_fmt(dz['left'])}"])
    tables = [Table("Model the controller runs (designed from and predicted with)",
                    ["quantity", "value"], rows)]
    d = summary["design"]
    if d is None:  # the design failed (summary["errors"] says why)
        tables.append(Table("Design of F, G (v = F x' + G x)", ["quantity", "value"],
                            [["design", "FAILED (see the errors above)"]]))
        return tables
    rows = [["method, domain", f"{d['method']}, {d['domain']}"
             + (f", Ts = {d['Ts']:g} s" if d.get("Ts") else "")],
            ["F", _mat(d["F"])], ["G", _mat(d["G"])],
            ["moved poles", _cplx(d["moved"])], ["targets", _cplx(d["targets"])],
            ["open-loop poles", _cplx(d["open_loop_poles"])],
            ["closed-loop poles (no delay)", _cplx(d["closed_loop_poles"])],
            ["condition number, solve residual",
             f"{_fmt(d['condition_number'])}, {_fmt(d['solve_residual'])}"]]
    if "delayed_rightmost_roots" in d:
        rows.append(["rightmost roots with the delay and no predictor",
                     _cplx(d["delayed_rightmost_roots"][:4])])
    tables.append(Table("Design of F, G (v = F x' + G x)", ["quantity", "value"], rows))
    if "predictor" in d:
        f = d["predictor"]
        var = "s" if f["domain"] == "s" else "z"
        rows = [[f"phi({var}) numerator (highest power first)", _fmt(f["num"])],
                [f"phi({var}) denominator", _fmt(f["den"])],
                ["interpolation residuals", _fmt(f["residuals"]["interpolation"])]]
        if var == "s":
            rows.insert(0, ["tau_f [s], resonances [rad/s]",
                            f"{f['tau_f']:g}, {_fmt(f['resonances'])}"])
        else:
            rows.insert(0, ["a, Ts [s], delay steps", f"{f['a']:.6g}, {f['Ts']:g}, "
                                                      f"{f['delay_steps']}"])
            rows.append(["cancelled poles (z)", ", ".join(f["poles"])])
        tables.append(Table("Filtered Smith predictor filter (Appendix B)", ["quantity",
                                                                              "value"], rows))
    ob = summary["observer"]
    if ob:
        rows = [["kind, Ts [s], beta", f"{ob['kind']}, {ob['Ts']:g}, {ob['beta']:g}"],
                ["gains K_r, K_l", f"{_fmt(ob['gain_right'])}, {_fmt(ob['gain_left'])}"],
                ["initial estimates b_r, b_l",
                 f"{_fmt(ob['initial_right'])}, {_fmt(ob['initial_left'])}"]]
        if "Ad" in ob:
            rows += [["delay in samples d", _fmt(ob["delay_steps"])], ["Ad", _mat(ob["Ad"])],
                     ["Bd", _mat(ob["Bd"])], ["Bd^+", _mat(ob["Bd_pinv"])]]
        tables.append(Table("Dead-zone compensation and observer (UIO, eqs. 4.8-4.17)",
                            ["quantity", "value"], rows))
    if summary["appendix_c"]:
        tables.append(Table(
            "Appendix C check: P(z) = z^-1 / (1 - z^-1 + K Ts z^(-d-1))",
            ["gain", "K Ts", "d", "spectral radius", "P(z) stable", "||P(z)(1 - z^-1)||_inf d",
             "small-gain condition met"],
            [[r["label"], r["gain"] * r["Ts"], r["delay_steps"], r["spectral_radius"],
              r["stable"], r["norm_times_d"], r["satisfied"]] for r in summary["appendix_c"]],
            note="The small-gain condition is sufficient only (ERRATA E11); convergence is "
                 "checked in the simulations below."))
    lcs = summary.get("limit_cycles") or {}
    if lcs and "error" not in lcs:
        rows = []
        for loop, a in lcs.items():
            if not a["limit_cycles"]:
                rows.append([loop, "-", "-", "-", "-", "-", a["note"]])
            for lc in a["limit_cycles"]:
                rows.append([loop, lc["omega"], lc["amplitude"], lc["describing_function"],
                             lc["crossing"][0], lc["stable"], lc["stability_method"]])
        tables.append(Table("Predicted dead-zone limit cycles (describing function, no "
                            "compensation)", ["loop", "omega [rad/s]", "amplitude A of v",
                                              "N(A)", "crossing Re L", "stable", "how"], rows,
                            note="delay-free: the dissertation's loop L(s) = -(sF + G)H(s)B; "
                                 "predictor: the discrete FSP loop the controller closes "
                                 "(ERRATA E16)."))
    return tables


def _comparison_table(rows: list[dict[str, Any]]) -> Any:

    codes = errata_codes()
    return Table("Printed in the dissertation vs computed here (live)",
                 ["quantity", "printed", "computed", "max |difference|", "agree", "note"],
                 [[r["quantity"], r["printed"],
                   f"FAILED: {r['error']}" if r.get("error") else r["computed"],
                   _fmt(r["max_abs_difference"]), agreement_mark(r, codes), r["note"]]
                  for r in rows],
                 note=f"agree: within half a unit of the last printed digit. "
                      f"{printed_agreement(rows).line()}: the notes link the entry of the "
                      "errata that explains a difference.")


def _metrics_table(st: StudyResult) -> Any:

    rows = []
    for s in st.scenarios:
        m = s.metrics
        tr, tl = m["time_to_2pct"]["right"], m["time_to_2pct"]["left"]
        osc = m.get("v_oscillation") or [{}]
        rows.append([
            s.label, m["diverged_at"] if m["diverged"] else "no",
            m["max_abs_x_last10"], m["rms_x_last10"], m["peak_abs_x"],
            _fmt(m["settling_time_5pct"]), _fmt(m["final_estimates"]["right"]),
            _fmt(m["final_estimates"]["left"]), f"{_fmt(tr)} / {_fmt(tl)}",
            _fmt(osc[0].get("amplitude")), m["control_effort"],
        ])
    return Table(f"Metrics ({'quick' if st.quick else 'full'} run, t = 0-{st.horizon:g} s)",
                 ["scenario", "diverged at [s]", "max |x| last 10 %", "RMS x last 10 %",
                  "peak |x|", "settling 5 % [s]", "final b_r", "final b_l",
                  "2 % reached b_r / b_l [s]", "amplitude of v1 (last 20 %)",
                  "int u_bar^2 dt"], rows)


def _report_sections(runs: list[CaseRun], root: Path) -> list[Any]:

    sections = []
    for cr in runs:
        s = cr.summary
        children = []
        for st in cr.studies.values():
            paras = []
            if st.claim:
                paras.append(f"The dissertation: {st.claim}")
            paras += [f"Our run - {f}" for f in st.findings()]
            children.append(Section(
                title=f"{st.name}: {st.title}", paragraphs=paras,
                tables=[_metrics_table(st)] if st.scenarios else [],
                figures=[FigureRef(f.path.relative_to(root).as_posix(), f.caption)
                         for f in st.figures],
                anchor=f"{cr.folder}-{st.name}", group=st.name))
        paras = [s["description"] or "(no description)", f"source: {s['source']}"]
        paras += [f"ERROR {e}" for e in cr.errors]
        try:
            tables = _case_tables(s)
            if s["printed_vs_computed"]:
                tables.append(_comparison_table(s["printed_vs_computed"]))
        except (KeyError, TypeError, ValueError) as exc:  # a part missing: say so, go on
            tables = []
            paras.append(f"ERROR the case's tables could not be drawn: {exc!r}")
        sections.append(Section(title=f"{cr.name}: {s['description']}".rstrip(": "),
                                paragraphs=paras, tables=tables, children=children,
                                anchor=cr.folder))
    return sections


def _why(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, ReceptanceError) else (
        f"internal error: {type(exc).__name__}: {exc}")


def _failure(case: str, study: str, exc: BaseException) -> str:
    return f"{case}: {study}: {_why(exc)}"


def run_cases(
    case_specs: Any = None,
    out_dir: str | Path = "receptance-results",
    *,
    quick: bool = False,
    progress: bool = True,
    formats: tuple[str, ...] = ("png",),
    workers: int | None = None,
    beyond: bool = False,
) -> RunSummary:
    """Run every study of every case; write figures, ``report.html`` and ``summary.json``.

    Parameters
    ----------
    case_specs : sequence of (Case, str or Path), optional
        Cases, built-in names or case-file paths; default (None or empty): the four
        built-ins.
    out_dir : path-like
        Output folder (created); one sub-folder of figures per case.
    quick : bool
        Shorter horizons (see :meth:`Study.horizon`).
    progress : bool
        Show a progress bar over the studies (rich).
    formats : tuple of str
        Figure formats; the report uses the first (PNG by default), e.g. ``("png", "svg")``.
    workers : int, optional
        Processes drawing the figures while the next studies simulate (default
        :func:`figure_workers`); 1 draws them in this process, after each study.
    beyond : bool
        Also run the studies beyond the dissertation where a case admits them: the delay
        robustness maps and input disturbances (one-input cases with a delay and a
        predictor) and the compensated saturation/backlash loops (Test case I). They take
        minutes, so they are opt-in; never in a quick run.

    Returns
    -------
    RunSummary
        Paths of the report, the summary and the figures; ``line()`` is the closing line.

    Raises
    ------
    ReceptanceError
        A case cannot be loaded or designed (studies that fail are reported instead).
    """

    from receptance import __version__

    t0 = time.perf_counter()
    if isinstance(case_specs, (str, Path, Case)):
        case_specs = [case_specs]  # one case
    try:
        specs = list(case_specs) if case_specs else builtin_names()
    except TypeError:
        raise CaseFileError("case_specs must be a list of cases, names or paths, got "
                            f"{type(case_specs).__name__}") from None
    cases = [as_case(c) for c in specs]
    out = Path(out_dir)
    try:  # before any study runs: an unusable folder is bad input, not lost work
        if out.exists() and not out.is_dir():
            raise CaseFileError(f"the results folder {out} is a file; give a folder to --out")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".receptance-write-check"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CaseFileError(f"cannot write the results folder {out}: {exc.strerror or exc}; "
                            "give a writable --out folder") from None
    out.mkdir(parents=True, exist_ok=True)
    taken: set[str] = set()
    plan = [(c, _folder(c.name, taken), studies_for(c)) for c in cases]
    total = sum(len(st) for _, _, st in plan)
    drawing = _Drawing(1 if total < 2 else figure_workers() if workers is None else workers)
    bar = task = None
    if progress:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        bar = Progress(TextColumn("{task.description:<40}"), BarColumn(),
                       TextColumn("{task.completed}/{task.total} studies"), TimeElapsedColumn())
        bar.start()
        task = bar.add_task("receptance run", total=total)
    runs: list[CaseRun] = []
    figures: list[Path] = []
    errors: list[str] = []
    units = {folder: metric_units(case) for case, folder, _ in plan}
    # (errors of the case, its results, study, result, its figure files when drawn)
    pending: list[tuple[list[str], dict[str, StudyResult], str, StudyResult,
                        Callable[[], list[FigureFile] | str]]] = []
    try:
        for case, folder, studies in plan:
            try:
                summary = case_summary(case)
            except Exception as exc:  # noqa: BLE001 - reported, the other parts still run
                summary = {"name": case.name, "description": case.description,
                           "source": str(case.source), "printed_vs_computed": [],
                           "errors": [f"{type(exc).__name__}: {exc}"]}
            results: dict[str, StudyResult] = {}
            case_errors: list[str] = [f"{case.name}: summary: {e}" for e in summary["errors"]]
            errors += case_errors
            for st in studies:
                if bar is not None:
                    bar.update(task, description=f"{case.name}: {st.name}")
                try:
                    res = run_study(case, st.name, quick=quick)
                    drawn = drawing.submit(case, res, out / folder, formats)
                except Exception as exc:  # noqa: BLE001 - reported; the other studies run
                    msg = _failure(case.name, st.name, exc)
                    case_errors.append(msg)
                    errors.append(msg)
                else:
                    results[st.name] = res
                    pending.append((case_errors, results, st.name, res, drawn))
                if bar is not None:
                    bar.advance(task)
            if beyond and not quick:  # opt-in: delay maps, input disturbances (issue 17),
                # the compensated nonlinear loops (issue 14, Test case I)
                from receptance.plots.compensation import compensation_report
                from receptance.plots.delay import robustness_study

                for name, study in (("delay_disturbance", robustness_study),
                                    ("compensation", compensation_report)):
                    try:
                        extra = study(case, out / folder, formats)
                    except Exception as exc:  # noqa: BLE001 - reported; the others run
                        msg = _failure(case.name, name, exc)
                        case_errors.append(msg)
                        errors.append(msg)
                        continue
                    if extra is not None:
                        results[extra.name] = extra
                        figures += [f.path.with_suffix(f".{fmt}") for f in extra.figures
                                    for fmt in formats]
            if is_builtin(case) and "limit_cycle" in results:
                rows = jsonable(compare_printed(case, results))
                new = [f"{case.name}: summary: printed vs computed: {r['quantity']}: "
                       f"{r['error']}" for r in rows if r.get("error")]
                new = [e for e in new if e not in case_errors]
                case_errors += new
                errors += new
                summary["printed_vs_computed"] = rows
            runs.append(CaseRun(case.name, folder, summary, results, case_errors))
        for case_errors, results, name, res, drawn in pending:
            got = drawn()
            if isinstance(got, str):
                msg = f"{res.case}: {name}: {got}"
                case_errors.append(msg)
                errors.append(msg)
                del results[name]
            else:
                res.figures = got
                for f in got:
                    figures += [f.path.with_suffix(f".{fmt}") for fmt in formats]
    finally:
        drawing.close()
        if bar is not None:
            bar.stop()
    wall = time.perf_counter() - t0
    report = write_report(
        out / "report.html", "receptance: Chapter 4 test cases, end to end",
        _report_sections(runs, out), errata=True,
        intro=(f"{len(runs)} case(s), {'quick' if quick else 'full'} run, "
               f"{wall:.1f} s of computation. Every number below was computed by receptance "
               f"{__version__} for this report; 'printed' values are quoted from Duarte (2022) "
               "and compared with them."))
    data = {
        "generator": f"receptance {__version__}",
        "quick": quick,
        "wall_time_s": wall,
        "errors": errors,
        "cases": {cr.folder: {"units": units[cr.folder], "summary": cr.summary,
                              "errors": cr.errors,
                              "studies": {k: v.to_dict(out) for k, v in cr.studies.items()}}
                  for cr in runs},
    }
    store.prune()  # the figure store: the most recently used files up to its limit
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(jsonable(data), indent=1, allow_nan=False) + "\n",
                            encoding="utf-8")
    return RunSummary(out_dir=out, report=report, summary=summary_path, figures=figures,
                      cases=runs, wall_time=time.perf_counter() - t0, quick=quick,
                      errors=errors)
