"""Self-contained HTML reports (floor 5).

A report is a list of :class:`Section` objects holding paragraphs, tables and figures.
Figures are PNG files *beside* the report, referred to by relative path, so they can be
reused (in a paper, say); nothing is loaded from outside the output folder, and every
value is HTML-escaped.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from receptance.errors import ReceptanceError

__all__ = ["FigureRef", "ReportError", "Section", "Table", "render_html", "write_report"]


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
    """A titled part of a report; sections nest."""

    title: str
    paragraphs: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[FigureRef] = field(default_factory=list)
    children: list[Section] = field(default_factory=list)
    anchor: str = ""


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
nav ul { columns: 2; } .note { color: #555; font-size: .9em; }
.bad { color: #a00; font-weight: 600; } .good { color: #070; font-weight: 600; }
"""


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


def _render_section(sec: Section, level: int, root: Path | None) -> str:
    h = min(level, 6)
    anchor = f' id="{html.escape(sec.anchor)}"' if sec.anchor else ""
    out = [f"<section><h{h}{anchor}>{html.escape(sec.title)}</h{h}>"]
    out += [f"<p>{html.escape(p)}</p>" for p in sec.paragraphs]
    for t in sec.tables:
        out.append(f"<table><caption>{html.escape(t.title)}</caption><tr>")
        out += [f"<th>{html.escape(str(c))}</th>" for c in t.header]
        out.append("</tr>")
        for row in t.rows:
            out.append("<tr>" + "".join(f"<td>{_cell(c)}</td>" for c in row) + "</tr>")
        out.append("</table>")
        if t.note:
            out.append(f'<p class="note">{html.escape(t.note)}</p>')
    for f in sec.figures:
        if root is not None:
            _check_figure(root, f)
        src = html.escape(Path(f.path).as_posix(), quote=True)
        alt = html.escape(f.caption or Path(f.path).stem, quote=True)
        out.append(
            f'<figure><img src="{src}" alt="{alt}" loading="lazy">'
            f"<figcaption>{html.escape(f.caption)}</figcaption></figure>"
        )
    for child in sec.children:
        out.append(_render_section(child, level + 1, root))
    out.append("</section>")
    return "\n".join(out)


def render_html(
    title: str, sections: list[Section], *, intro: str = "", root: Path | None = None
) -> str:
    """Render a report as one HTML string (figures checked against ``root`` if given)."""
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(
        f'<li><a href="#{html.escape(s.anchor)}">{html.escape(s.title)}</a></li>'
        for s in sections
        if s.anchor
    )
    body = "\n".join(_render_section(s, 2, root) for s in sections)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"
        f"<h1>{html.escape(title)}</h1>"
        f'<p class="note">Generated by receptance on {html.escape(stamp)}.</p>'
        + (f"<p>{html.escape(intro)}</p>" if intro else "")
        + (f"<nav><ul>{toc}</ul></nav>" if toc else "")
        + body
        + "</body></html>\n"
    )


def write_report(
    path: str | Path, title: str, sections: list[Section], *, intro: str = ""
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

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ReportError
        A figure is missing, absolute, or outside the report's folder.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = render_html(title, sections, intro=intro, root=path.parent)
    path.write_text(text, encoding="utf-8")
    return path
