"""Open an HTML report in Debian's chromium (driven by playwright) and check it.

Used by tests/evals/test_report_browser.py, and by hand to refresh the screenshot
committed under docs/:

    receptance run case1 case4 --quick --out /tmp/report
    python tests/browser_check.py /tmp/report/report.html docs/img/report.png \
        "Printed in the dissertation"

(the optional last argument scrolls the screenshot to the last heading or table caption
that contains it: here Test case IV's printed-vs-computed table).

No browser is downloaded: playwright drives the system chromium (``apt-get install
chromium``; .ci/run installs it when /usr/bin/chromium is missing).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

_IMAGES = """() => Array.from(document.images).map(i => [i.getAttribute('src'), i.naturalWidth])"""
_LINKS = """() => Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'))"""
_IDS = """() => Array.from(document.querySelectorAll('[id]')).map(e => e.id)"""
_EAGER = """() => { for (const i of document.images) i.loading = 'eager'; }"""
_LOADED = """() => Array.from(document.images).every(i => i.complete)"""
_SCROLL = """(text) => {
    const hits = Array.from(document.querySelectorAll('h1,h2,h3,h4,caption'))
        .filter(e => e.textContent.includes(text));
    if (!hits.length) return false;
    hits[hits.length - 1].scrollIntoView({block: 'start'});
    return true;
}"""


@contextmanager
def chromium() -> Iterator[Any]:
    """A playwright browser context on the system chromium (one launch for many checks)."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.is_file():
        raise FileNotFoundError(f"{CHROMIUM} is missing: apt-get install -y chromium")
    with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        # chromium's crash reporter writes under $HOME/.config whatever the profile: give it
        # the temporary profile as its home (the suite must write nothing into the user's)
        home = {"HOME": profile, "XDG_CONFIG_HOME": profile, "XDG_CACHE_HOME": profile}
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), headless=True, args=ARGS,
            viewport={"width": 1280, "height": 900}, env={**os.environ, **home})
        try:
            yield ctx
        finally:
            ctx.close()


def check_report(report: Path, screenshot: Path | None = None, at: str = "",
                 browser: Any = None) -> dict:
    """Load ``report`` (and every page it links) in chromium; return what went wrong.

    ``screenshot``: a PNG of the report's first screen, or of the screen that starts at the
    last heading or caption containing ``at``. ``browser``: a context of :func:`chromium`
    to reuse (else one is launched for this check).

    Returns
    -------
    dict
        ``console`` (error messages and page errors), ``images`` (sources whose
        ``naturalWidth`` is 0), ``links`` (links whose file or anchor does not exist),
        ``counts`` (images, links and pages checked).
    """
    if browser is None:
        with chromium() as ctx:
            return check_report(report, screenshot, at, ctx)
    report = Path(report).resolve()
    problems: dict = {"console": [], "images": [], "links": [], "counts": {}}
    pages_ids: dict[Path, set[str]] = {}
    n_images = n_links = 0
    page = browser.new_page()
    try:
        page.on("console", lambda m: m.type == "error" and problems["console"].append(
            f"{m.text} ({m.location.get('url', '')})"))
        page.on("pageerror", lambda e: problems["console"].append(str(e)))
        todo, links = [report], []
        while todo:
            path = todo.pop()
            if path in pages_ids:
                continue
            page.goto(path.as_uri(), wait_until="load")
            page.evaluate(_EAGER)
            page.wait_for_function(_LOADED, timeout=30_000)
            for src, width in page.evaluate(_IMAGES):
                n_images += 1
                if not width:
                    problems["images"].append(f"{path.name}: {src}")
            pages_ids[path] = set(page.evaluate(_IDS))
            if path == report and screenshot is not None:
                if at and not page.evaluate(_SCROLL, at):
                    problems["links"].append(f"nothing to scroll to: {at!r}")
                Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(screenshot))
            for href in page.evaluate(_LINKS):
                url = urlparse(href)
                if url.scheme or url.netloc:
                    problems["links"].append(f"{path.name}: external link {href}")
                    continue
                target = (path.parent / unquote(url.path)).resolve() if url.path else path
                links.append((path, href, target, url.fragment))
                if target.suffix == ".html" and target.is_file():
                    todo.append(target)
        for page_path, href, target, fragment in links:
            n_links += 1
            if not target.is_file():
                problems["links"].append(f"{page_path.name}: {href} (no such file)")
            elif fragment and fragment not in pages_ids.get(target, set()):
                problems["links"].append(f"{page_path.name}: {href} (no such anchor)")
    finally:
        page.close()
    problems["counts"] = {"images": n_images, "links": n_links, "pages": len(pages_ids)}
    return problems


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3, 4):
        sys.exit("usage: python tests/browser_check.py REPORT.html [SCREENSHOT.png [TEXT]]")
    found = check_report(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None,
                         sys.argv[3] if len(sys.argv) > 3 else "")
    print(found["counts"])
    bad = [f"{k}: {v}" for k in ("console", "images", "links") for v in found[k]]
    print("\n".join(bad) or "no console errors, every image loaded, every link resolves")
    sys.exit(1 if bad else 0)
