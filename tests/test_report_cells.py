"""smcsq report on hand-written result folders: what a CSV cell or a folder name holds is
shown as text (a ``<script>`` cell comes out escaped), and every link and picture of
the index and of the study pages, URL-decoded, leads to the file, folder or anchor it
names -- also for folder names with spaces, ``#``, ``?`` and ``%``."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from urllib.parse import unquote, urlsplit

import pytest
from typer.testing import CliRunner

from smcsq.cli.commands import app

SCRIPT = "<script>alert(1)</script>"
IMG = '<img src=x onerror="alert(2)">'
ODD = "a b#c%20d?e"  # a folder name a browser would read as path, fragment and query


class Page(HTMLParser):
    """Tags, links and the text of table cells of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.links: list[str] = []
        self.ids: set[str] = set()
        self.cells: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and not a.get("href", "#").startswith("#"):
            self.links.append(a["href"])
        if tag == "img":
            self.links.append(a["src"])
        if tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.cells.append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    root = tmp_path_factory.mktemp("report") / "results"
    sweep = root / "sweeps" / ODD
    (sweep / "tables").mkdir(parents=True)
    (sweep / "sweep.json").write_text(json.dumps({"sweep": "odd", "axes": [], "points": []}))
    (sweep / "tables" / "rms_error.csv").write_text(f"gamma,{IMG}\n1,{SCRIPT}\n2,0.25\n")
    (sweep / "sweep.csv").write_text("gamma\n1\n")
    (sweep / "heat map.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    run = root / "runs" / "r#1"
    run.mkdir(parents=True)
    (run / "metrics.csv").write_text(
        "scenario,controller,variable,metric,value,unit\n"
        f"s,{SCRIPT},x1,rms_error,0.5,m\ns,{SCRIPT},total,control_effort,2,N\n")
    (run / "manifest.json").write_text(json.dumps({"tracked_states": ["x1"],
                                                   "plant": {"inputs": []}}))
    tune = root / "tune" / "t?x"
    tune.mkdir(parents=True)
    (tune / "trials.csv").write_text(f"number,value,state\n0,1.5,{SCRIPT}\n")
    root = root.resolve()
    result = CliRunner().invoke(app, ["report", str(root)])
    assert result.exit_code == 0, result.output
    pages = {}
    for path in sorted(root.rglob("*.html")):
        parsed = Page()
        parsed.feed(path.read_text())
        pages[path] = (path.read_text(), parsed)
    assert len(pages) == 4  # the index and one page per study
    return root, pages


def test_csv_cells_are_shown_as_text(page):
    _, pages = page
    escaped = 0
    cells = []
    for path, (text, parsed) in pages.items():
        # The index's own search script only; no script, no img from a cell.
        assert parsed.tags.count("script") == (1 if path.name == "index.html" else 0), path
        assert "<script>alert" not in text and "onerror" not in " ".join(parsed.tags)
        escaped += text.count("&lt;script&gt;alert(1)&lt;/script&gt;")
        cells += parsed.cells
    assert escaped >= 3  # a sweep table, a run's controller, a tune table
    # Read back as text, each cell is what the file holds.
    assert SCRIPT in cells and IMG in cells
    assert sum(parsed.tags.count("img") for _, parsed in pages.values()) == 1  # the figure


def test_every_link_leads_to_what_it_names(page):
    root, pages = page
    folders = set()
    for path, (_, parsed) in pages.items():
        assert parsed.links, path
        for href in parsed.links:
            parts = urlsplit(href)
            # No part of a folder name is read as a query or a scheme; a fragment is an
            # anchor of the page it points to.
            assert not (parts.scheme or parts.netloc or parts.query), href
            target = (path.parent / unquote(parts.path)).resolve()
            assert target.exists(), href
            if parts.fragment:
                assert unquote(parts.fragment) in pages[target][1].ids, href
            if href.endswith("/"):
                folders.add(str(target.relative_to(root.resolve())))
    assert folders == {f"sweeps/{ODD}", "runs/r#1", "tune/t?x"}
