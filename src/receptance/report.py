"""Self-contained HTML reports (floor 5).

A report is a list of :class:`Section` objects holding paragraphs, tables and figures.
Figures are PNG files *beside* the report, referred to by relative path, so they can be
reused (in a paper, say); each opens full size when clicked. Nothing is loaded from
outside the output folder, and every value is HTML-escaped.

The errata of the project (``docs/errata.md``, shipped in the package as
``receptance/errata.md``) are written beside the report as ``errata.html``; every code
the report cites (``E43``, ``N1``) links to its entry, and :func:`printed_agreement`
counts the printed values that agree and those that the errata explain.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path
from typing import Any

from receptance.errors import ReceptanceError

__all__ = [
    "Agreement",
    "Erratum",
    "FigureRef",
    "Mark",
    "ReportError",
    "Section",
    "Table",
    "agreement_mark",
    "cited_codes",
    "errata_codes",
    "load_errata",
    "printed_agreement",
    "render_errata",
    "render_html",
    "write_report",
]

#: the file the errata page is written to, beside the report
ERRATA_PAGE = "errata.html"
_CODE = re.compile(r"(?<![\w.])([EN][0-9]{1,2})(?!\w|\.[0-9])")


class ReportError(ReceptanceError):
    """A report refers to a figure that is missing or outside its folder."""


@dataclass
class FigureRef:
    """A figure file (relative to the report's folder) and its caption."""

    path: str
    caption: str = ""


@dataclass
class Table:
    """A table: a title, a header row and rows of cells (formatted on output)."""

    title: str
    header: list[str]
    rows: list[list[Any]]
    note: str = ""


@dataclass
class Section:
    """A titled part of a report; sections nest.

    ``anchor`` makes the section a target of the navigation; ``group`` (a study's name,
    say) lists it under that name in the navigation "by study" as well.
    """

    title: str
    paragraphs: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[FigureRef] = field(default_factory=list)
    children: list[Section] = field(default_factory=list)
    anchor: str = ""
    group: str = ""


@dataclass(frozen=True)
class Mark:
    """A table cell shown in colour: ``kind`` is ``"agree"``, ``"explained"`` or ``"differ"``."""

    kind: str
    text: str


@dataclass(frozen=True)
class Erratum:
    """One entry of ``docs/errata.md``: its code, heading and table cells."""

    code: str
    group: str
    where: str
    printed: str
    computed: str
    severity: str
    test: str


@dataclass(frozen=True)
class Agreement:
    """Printed values against computed ones: how many agree, how many the errata explain."""

    agree: int
    total: int
    explained: int

    def line(self) -> str:
        """``"N of M printed values agree, K explained by errata"``."""
        return (f"{self.agree} of {self.total} printed values agree, "
                f"{self.explained} explained by errata")


def _errata_text() -> str:
    shipped = resources.files("receptance") / "errata.md"
    if shipped.is_file():  # an installed wheel
        return shipped.read_text(encoding="utf-8")
    checkout = Path(__file__).resolve().parents[2] / "docs" / "errata.md"
    if checkout.is_file():  # a source checkout (editable install)
        return checkout.read_text(encoding="utf-8")
    raise ReportError("the errata (receptance/errata.md) are missing from this installation")


def load_errata() -> list[Erratum]:
    """The entries of the project's errata, in the order of ``docs/errata.md``.

    Returns
    -------
    list of Erratum

    Raises
    ------
    ReportError
        The file is missing or an entry does not have the six columns.
    """
    out: list[Erratum] = []
    group = ""
    for line in _errata_text().splitlines():
        if line.startswith("## "):
            group = line[3:].strip()
        m = re.match(r"\|\s*([EN][0-9]{1,2})\s*\|", line)
        if not m:
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 6:
            raise ReportError(f"errata entry {m.group(1)} has {len(cells)} columns, not 6")
        out.append(Erratum(cells[0], group, *cells[1:]))
    return out


def errata_codes() -> set[str]:
    """The codes of the project's errata (``E1`` ... ``N8``)."""
    return {e.code for e in load_errata()}


def cited_codes(text: str) -> list[str]:
    """Errata codes cited in ``text``, ranges expanded (``"E31-E33"``: E31, E32, E33).

    Parameters
    ----------
    text : str
        Any text: a printed-vs-computed note, a docstring, a paragraph of the report.

    Returns
    -------
    list of str
        The codes in the order they appear (repeats kept); not checked against the errata.
    """
    text = re.sub(r"\b([EN])([0-9]{1,2})\s*-\s*[EN]?([0-9]{1,2})\b",
                  lambda m: " ".join(f"{m.group(1)}{k}"
                                     for k in range(int(m.group(2)), int(m.group(3)) + 1)),
                  text)
    return _CODE.findall(text)


def agreement_mark(row: dict[str, Any], codes: set[str] | None = None) -> Mark:
    """The coloured cell of one printed-vs-computed row.

    Parameters
    ----------
    row : dict
        A row of :func:`receptance.studies.printed.compare_printed`: its ``agree``, ``note``
        and ``error`` are read.
    codes : set of str, optional
        The codes of the errata (default: :func:`errata_codes`).

    Returns
    -------
    Mark
        ``agree``; ``explained`` when the values differ and the note cites an entry of the
        errata; ``differ`` otherwise (and whenever the row failed to compute).
    """
    codes = errata_codes() if codes is None else codes
    if row.get("agree") and not row.get("error"):
        return Mark("agree", "yes")
    cited = [c for c in cited_codes(str(row.get("note") or "")) if c in codes]
    if cited and not row.get("error"):
        return Mark("explained", f"no, explained ({', '.join(dict.fromkeys(cited))})")
    return Mark("differ", "no")


def printed_agreement(rows: list[dict[str, Any]]) -> Agreement:
    """Count printed values that agree and disagreeing ones an errata entry explains.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`receptance.studies.printed.compare_printed` (the ``printed_vs_computed``
        of ``summary.json``), of any number of cases.

    Returns
    -------
    Agreement
        A row that failed to compute counts as neither agreeing nor explained.
    """
    codes = errata_codes()
    marks = [agreement_mark(r, codes).kind for r in rows]
    return Agreement(marks.count("agree"), len(marks), marks.count("explained"))


_CSS = """
body { font-family: -apple-system, Segoe UI, Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; color: #222; line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #446; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #99a; margin-top: 2em; }
table { border-collapse: collapse; margin: .8em 0 1.2em; font-size: 0.92em; }
th, td { border: 1px solid #bbc; padding: .25em .6em; text-align: right; }
th { background: #eef; } td:first-child, th:first-child { text-align: left; }
caption { caption-side: top; font-weight: 600; text-align: left; padding-bottom: .3em; }
figure { display: inline-block; margin: .5em 1em 1em 0; vertical-align: top; max-width: 520px; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .88em; color: #444; }
nav ul ul, nav ul.studies { columns: 2; } .note { color: #555; font-size: .9em; }
.bad { color: #a00; font-weight: 600; } .good { color: #070; font-weight: 600; }
td.agree { background: #dff3df; color: #064; font-weight: 600; }
td.explained { background: #fdf1d6; color: #7a4a00; font-weight: 600; }
td.differ { background: #f9dcdc; color: #a00; font-weight: 600; }
td.text { text-align: left; }
table.errata td, table.errata th { text-align: left; vertical-align: top; }
table.errata td:last-child { overflow-wrap: anywhere; font-size: .85em; max-width: 24em; }
table.errata td:nth-child(3), table.errata td:nth-child(4) { max-width: 30em; }
tr:target { background: #fff3b0; outline: 2px solid #e0b000; }
td.agree, td.explained, td.differ { text-align: center; }
nav { background: #f6f6fa; border: 1px solid #dde; padding: .4em 1em; margin: 1em 0; }
nav h2 { border: 0; margin: .4em 0 .2em; font-size: 1.05em; }
nav li li { font-size: .92em; } a.top { font-size: .8em; font-weight: normal; margin-left: .6em; }
figure a { display: block; } td[id], tr[id] { scroll-margin-top: 1em; }
"""


def _linked(text: str, codes: set[str]) -> str:
    """Escape ``text`` and link the errata codes it cites."""
    out = html.escape(text)
    if not codes:
        return out
    return _CODE.sub(lambda m: (f'<a href="{ERRATA_PAGE}#{m.group(1)}">{m.group(1)}</a>'
                                if m.group(1) in codes else m.group(1)), out)


def _numeric(text: str) -> bool:
    """Whether every word of ``text`` is a number (``"-0.0103 -0.0103"``, ``"1e-3"``)."""
    words = re.sub(r"[,;()\[\]]", " ", text).split()
    try:
        [float(w) for w in words]
    except ValueError:
        return False
    return True


def _td(value: Any, codes: set[str]) -> str:
    if isinstance(value, Mark):
        return f'<td class="{html.escape(value.kind)}">{_linked(value.text, codes)}</td>'
    if isinstance(value, str):  # words read from the left, numbers line up on the right
        cls = "" if _numeric(value) else ' class="text"'
        return f"<td{cls}>{_linked(value, codes)}</td>"
    return f"<td>{_cell(value)}</td>"


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return html.escape(f"{value:.6g}")
    if isinstance(value, complex):
        return html.escape(f"{value.real:.6g}{value.imag:+.6g}j")
    return html.escape(str(value))


def _check_figure(root: Path, ref: FigureRef) -> None:
    rel = Path(ref.path)
    if rel.is_absolute() or ".." in rel.parts or "://" in ref.path:
        raise ReportError(
            f"figure {ref.path!r} must be a path relative to the report folder, inside it"
        )
    if not (root / rel).is_file():
        raise ReportError(f"figure {ref.path!r} does not exist in {root}")


def _render_section(sec: Section, level: int, root: Path | None, codes: set[str]) -> str:
    h = min(level, 6)
    anchor = f' id="{html.escape(sec.anchor)}"' if sec.anchor else ""
    top = '<a class="top" href="#contents">contents</a>' if sec.anchor else ""
    out = [f"<section><h{h}{anchor}>{html.escape(sec.title)}{top}</h{h}>"]
    out += [f"<p>{_linked(p, codes)}</p>" for p in sec.paragraphs]
    for t in sec.tables:
        out.append(f"<table><caption>{html.escape(t.title)}</caption><tr>")
        out += [f"<th>{html.escape(str(c))}</th>" for c in t.header]
        out.append("</tr>")
        for row in t.rows:
            out.append("<tr>" + "".join(_td(c, codes) for c in row) + "</tr>")
        out.append("</table>")
        if t.note:
            out.append(f'<p class="note">{_linked(t.note, codes)}</p>')
    for f in sec.figures:
        if root is not None:
            _check_figure(root, f)
        src = html.escape(Path(f.path).as_posix(), quote=True)
        alt = html.escape(f.caption or Path(f.path).stem, quote=True)
        out.append(
            f'<figure><a href="{src}" title="open full size">'
            f'<img src="{src}" alt="{alt}" loading="lazy"></a>'
            f"<figcaption>{html.escape(f.caption)}</figcaption></figure>"
        )
    for child in sec.children:
        out.append(_render_section(child, level + 1, root, codes))
    out.append("</section>")
    return "\n".join(out)


def _link(sec: Section, text: str | None = None) -> str:
    return (f'<a href="#{html.escape(sec.anchor, quote=True)}">'
            f"{html.escape(sec.title if text is None else text)}</a>")


def _navigation(sections: list[Section], errata: bool) -> str:
    """Contents by case (each with its studies) and by study (each with its cases)."""
    tops = [s for s in sections if s.anchor]
    if not tops:
        return ""
    by_case = "".join(
        f"<li>{_link(s)}"
        + ("<ul>" + "".join(f"<li>{_link(c)}</li>" for c in s.children if c.anchor) + "</ul>"
           if any(c.anchor for c in s.children) else "")
        + "</li>" for s in tops)
    groups: dict[str, list[tuple[Section, Section]]] = {}
    for s in tops:
        for c in s.children:
            if c.anchor and c.group:
                groups.setdefault(c.group, []).append((s, c))
    by_study = "".join(
        f"<li>{html.escape(g)}: "
        + ", ".join(_link(c, s.title.split(":")[0]) for s, c in members) + "</li>"
        for g, members in groups.items())
    out = [f'<nav id="contents"><h2>By case</h2><ul>{by_case}</ul>']
    if by_study:
        out.append(f'<h2>By study</h2><ul class="studies">{by_study}</ul>')
    if errata:
        out.append(f'<h2>Errata</h2><ul><li><a href="{ERRATA_PAGE}">the errata and findings '
                   "that the notes cite (E: slips of the text, N: our findings)</a></li></ul>")
    out.append("</nav>")
    return "".join(out)


def render_html(
    title: str,
    sections: list[Section],
    *,
    intro: str = "",
    root: Path | None = None,
    errata: bool = False,
) -> str:
    """Render a report as one HTML string (figures checked against ``root`` if given).

    Parameters
    ----------
    title : str
        The page's title and first heading.
    sections : list of Section
        The content; top-level sections with an ``anchor`` make the navigation by case,
        their children with a ``group`` the navigation by study.
    intro : str
        Optional opening paragraph.
    root : Path, optional
        The report's folder: every figure must exist inside it.
    errata : bool
        Link the codes of the project's errata cited in the text to ``errata.html`` (see
        :func:`write_report`), and name that page in the navigation.

    Returns
    -------
    str
        The page, every value HTML-escaped.

    Raises
    ------
    ReportError
        A figure is missing, absolute or outside ``root``.
    """
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    codes = errata_codes() if errata else set()
    body = "\n".join(_render_section(s, 2, root, codes) for s in sections)
    return _page(title, f'<p class="note">Generated by receptance on {html.escape(stamp)}.</p>'
                 + (f"<p>{_linked(intro, codes)}</p>" if intro else "")
                 + _navigation(sections, errata) + body)


def _page(title: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{html.escape(title)}</h1>{body}</body></html>\n")


def _inline(text: str) -> str:
    """Escape a cell of errata.md, rendering its ``code`` spans and **bold**."""
    out = html.escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def render_errata(report: str = "report.html") -> str:
    """The errata page: every entry of ``docs/errata.md`` with an anchor per code.

    Parameters
    ----------
    report : str
        The file name of the report the page links back to.

    Returns
    -------
    str
        The page (HTML); each entry's row has its code as ``id``.
    """
    parts = [f'<p><a href="{html.escape(report, quote=True)}">back to the report</a></p>',
             "<p>What in Duarte (2022) does not reproduce as printed (E), findings of our own "
             "(N), and the test of receptance that shows each. Severity A: the printed form "
             "gives wrong results; B: the right reading is needed to reproduce the numbers; "
             "C: notation.</p>"]
    group = None
    for e in load_errata():
        if e.group != group:
            if group is not None:
                parts.append("</table>")
            group = e.group
            parts.append(f'<h2>{html.escape(group)}</h2><table class="errata"><tr><th>code</th>'
                         "<th>where</th>"
                         "<th>printed</th><th>what receptance computes</th><th>sev.</th>"
                         "<th>test</th></tr>")
        parts.append(f'<tr id="{html.escape(e.code)}"><td>{html.escape(e.code)}</td>'
                     + "".join(f"<td>{_inline(c)}</td>"
                               for c in (e.where, e.printed, e.computed, e.severity, e.test))
                     + "</tr>")
    if group is not None:
        parts.append("</table>")
    return _page("receptance: errata and findings", "".join(parts))


def write_report(
    path: str | Path,
    title: str,
    sections: list[Section],
    *,
    intro: str = "",
    errata: bool = False,
) -> Path:
    """Write ``report.html`` (or ``path``); figures must already be in its folder.

    Parameters
    ----------
    path : str or Path
        The HTML file to write.
    title : str
        Report title.
    sections : list of Section
        The content.
    intro : str
        Optional opening paragraph.
    errata : bool
        Also write the project's errata as ``errata.html`` beside the report, and link the
        codes the report cites to their entries.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ReportError
        A figure is missing, absolute, or outside the report's folder; the errata are
        missing from the installation.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = render_html(title, sections, intro=intro, root=path.parent, errata=errata)
    if errata:
        (path.parent / ERRATA_PAGE).write_text(render_errata(path.name), encoding="utf-8")
    path.write_text(text, encoding="utf-8")
    return path
