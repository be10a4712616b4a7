"""The documentation site built by ``make docs`` (``make test`` builds it before pytest).

The tests read ``build/docs``; without a build (pytest run on its own) they are skipped.
"""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "docs"
DOCS = ROOT / "docs"

#: The pages of the task list of the documentation issue, as built HTML files.
TASK_PAGES = {
    "index.html": "the landing page",
    "reproduce.html": "Reproduce the paper",
    "report.html": "Read the report",
    "controller.html": "Your own controller",
    "envs.html": "Gymnasium environments",
    "swingup.html": "From hanging",
    "see-it-move.html": "See it move",
    "robustness.html": "A robustness study",
    "cluster.html": "A campaign on a cluster",
    "corrections.html": "the paper's corrections",
    "design/index.html": "Design notes",
    "api/index.html": "API reference",
}
#: One API page per public layer.
API_PAGES = ("model", "reference", "control", "simulation", "analysis", "plots", "report")

built = pytest.mark.skipif(not (BUILD / "index.html").is_file(),
                           reason="build/docs not built (run `make docs`)")


class _Refs(HTMLParser):
    """Every URL a page makes the browser load or link: src/href of script, link, img, ..."""

    LOADS = {"script": "src", "img": "src", "link": "href", "iframe": "src", "source": "src",
             "video": "src", "audio": "src", "embed": "src", "object": "data"}

    def __init__(self) -> None:
        super().__init__()
        self.loads: list[tuple[str, str]] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        attr = self.LOADS.get(tag)
        if attr and a.get(attr):
            self.loads.append((tag, a[attr]))
        if a.get("srcset"):
            self.loads.append((tag, a["srcset"]))
        style = a.get("style") or ""
        for url in re.findall(r"url\(([^)]*)\)", style):
            self.loads.append((tag, url))


def _parse(path: Path) -> _Refs:
    p = _Refs()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def _remote(url: str) -> bool:
    return bool(re.match(r"\s*['\"]?(https?:)?//", url))


def test_remote_detection():
    """The check below recognises remote URLs, protocol-relative ones too, and only those."""
    assert _remote("https://fonts.googleapis.com/css") and _remote("http://x/y.js")
    assert _remote("//cdn.example/x.js") and _remote("'https://x/y.woff2'")
    assert not _remote("_static/furo.js") and not _remote("../_static/x.css")
    p = _Refs()
    p.feed('<link rel="stylesheet" href="https://cdn/x.css"><script src="a.js"></script>'
           '<img src="//cdn/i.png"><div style="background: url(https://cdn/b.png)"></div>')
    assert [u for _, u in p.loads if _remote(u)] == ["https://cdn/x.css", "//cdn/i.png",
                                                     "https://cdn/b.png"]


@built
@pytest.mark.parametrize("page", sorted(TASK_PAGES))
def test_task_page_is_built(page):
    path = BUILD / page
    assert path.is_file(), f"{TASK_PAGES[page]} ({page}) is missing from build/docs"
    assert len(_parse(path).ids) > 0


@built
@pytest.mark.parametrize("layer", API_PAGES)
def test_api_page_documents_its_layer(layer):
    """Each layer's page holds the autodoc entries of that package's public names."""
    path = BUILD / "api" / f"{layer}.html"
    assert path.is_file(), f"API page of pendubot.{layer} is missing"
    import importlib

    mod = importlib.import_module(f"pendubot.{layer}")
    ids = _parse(path).ids
    documented = [n for n in mod.__all__ if f"pendubot.{layer}.{n}" in ids]
    # constants without a docstring are not rendered by autodoc; every class and function is
    for name in mod.__all__:
        obj = getattr(mod, name)
        if callable(obj):
            assert name in documented, f"pendubot.{layer}.{name} is not in {path.name}"


@built
def test_corrections_have_stable_anchors():
    """The code cites ``docs/corrections.md, correction N``: every N it cites has an anchor."""
    ids = _parse(BUILD / "corrections.html").ids
    cited = set()
    for src in (ROOT / "src").rglob("*.py"):
        cited |= {int(n) for n in re.findall(r"\bcorrections? (\d+)", src.read_text())}
    assert cited, "no citation found: the pattern is wrong"
    for n in sorted(cited):
        assert f"correction-{n}" in ids, f"correction {n} is cited but has no anchor"
    assert {"conventions", "paper-does-not-show"} <= ids


@built
def test_no_page_loads_a_remote_asset():
    """Every script, stylesheet, font and image of the site is local (it works offline)."""
    pages = sorted(BUILD.rglob("*.html"))
    assert len(pages) >= len(TASK_PAGES)
    bad = []
    for page in pages:
        for tag, url in _parse(page).loads:
            if _remote(url):
                bad.append(f"{page.relative_to(BUILD)}: <{tag}> {url}")
    for css in BUILD.rglob("*.css"):
        for url in re.findall(r"url\(([^)]*)\)", css.read_text(encoding="utf-8", errors="replace")):
            if _remote(url):
                bad.append(f"{css.relative_to(BUILD)}: url({url})")
        for url in re.findall(r"@import\s+['\"]([^'\"]+)", css.read_text(encoding="utf-8",
                                                                         errors="replace")):
            if _remote(url):
                bad.append(f"{css.relative_to(BUILD)}: @import {url}")
    assert not bad, "remote assets:\n" + "\n".join(bad)


def test_every_task_page_has_a_source():
    """The sources exist even without a build (a page renamed away fails here first)."""
    for page in TASK_PAGES:
        stem = page[: -len(".html")]
        assert (DOCS / f"{stem}.md").is_file() or (DOCS / f"{stem}.rst").is_file(), stem
