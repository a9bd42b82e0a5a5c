"""The book builds without a single warning, and every page of it renders in a real browser.

The build runs ``jupyter-book build <repo> -W --keep-going --all`` into ``<repo>/_build/html``, once per test
session. It executes nothing: the pages show the notebooks' committed outputs, which nbval recomputes and compares
in the same test command, so the HTML checked here is the book as published.

The browser check serves ``_build/html`` on 127.0.0.1 and opens every page of ``_toc.yml`` in headless Chromium
(``$ACTEACH_CHROMIUM``, else the first of chromium, chromium-browser, google-chrome on PATH;
``apt-get install chromium`` on Debian). On each page: the console shows no error, no
request leaves the local server (the book must not depend on the network), every equation is typeset by the local
MathJax without a TeX error, every image has loaded, and no code block scrolls sideways (the window is 1280 pixels
wide; cell outputs, printed text, may). A full-page screenshot of each page is saved to
``_build/screenshots/<folder>-<page>.png`` (``book-intro.png``, ``notebooks-critic_targets.png``, ...).

No line of code the book shows (the included code, the fenced blocks, the notebooks' code
cells) is wider than the book's column, 90 characters.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import threading
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
BUILD = REPO / "_build"
HTML = BUILD / "html"
SCREENSHOTS = BUILD / "screenshots"
BUILD_LOG = BUILD / "book-build.log"
LOG_TAIL_LINES = 80

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""The names Debian (chromium), Ubuntu (chromium-browser, a snap) and Google (google-chrome) give the browser."""


def find_chromium() -> Path | None:
    """The browser of the check: ``$ACTEACH_CHROMIUM``, else the first of :data:`BROWSERS` on PATH."""
    if os.environ.get("ACTEACH_CHROMIUM"):
        return Path(os.environ["ACTEACH_CHROMIUM"])
    found = next(filter(None, map(shutil.which, BROWSERS)), None)
    return Path(found) if found else None


CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PAGE_TIMEOUT_MS = 30_000

CODE_WIDTH = 90
"""The widest line a code block of the book may have: what the book's column shows without
scrolling sideways (pyproject.toml declares the same width for the package)."""

MATH_IN_MARKDOWN = re.compile(r"\$\$|\$[^$\s][^$\n]*\$|\{math\}|\\begin\{")
CODE_FENCE = re.compile(r"^(`{3,}|~{3,})(?![`~]*\{).*?^\1[ \t]*$", re.S | re.M)
"""A fenced code block (not a ```{directive}, whose body may hold math)."""
INLINE_CODE = re.compile(r"`[^`\n]+`")
SPHINX_PROBLEM = re.compile(r"\b(WARNING|ERROR|CRITICAL|SEVERE):")
"""How Sphinx and docutils report a problem (``file:line: WARNING: ...``). A kernel's own log lines, such as
ipykernel's ``[IPKernelApp] WARNING | ...`` about its local TCP transport, are not problems of the book."""


def toc_pages() -> list[str]:
    """Every page of ``_toc.yml`` (root, chapters and their sections, at any depth), without file extension."""
    toc = yaml.safe_load((REPO / "_toc.yml").read_text(encoding="utf-8"))
    pages = [toc["root"]]

    def walk(entries) -> None:
        for entry in entries or []:
            if "file" in entry:
                pages.append(entry["file"])
            walk(entry.get("sections"))
            walk(entry.get("chapters"))

    walk(toc.get("chapters"))
    for part in toc.get("parts") or []:
        walk(part.get("chapters"))
    return [str(Path(page).with_suffix("")) if Path(page).suffix in (".md", ".ipynb") else page for page in pages]


def page_source(page: str) -> Path:
    for suffix in (".md", ".ipynb"):
        candidate = REPO / f"{page}{suffix}"
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"no .md or .ipynb source for TOC page {page!r}")


def source_has_math(page: str) -> bool:
    """Whether the page's Markdown (a .md file, or a notebook's Markdown cells) contains math."""
    source = page_source(page)
    if source.suffix == ".ipynb":
        cells = json.loads(source.read_text(encoding="utf-8"))["cells"]
        text = "\n".join("".join(cell["source"]) for cell in cells if cell["cell_type"] == "markdown")
    else:
        text = source.read_text(encoding="utf-8")
    text = CODE_FENCE.sub("", text)
    text = INLINE_CODE.sub("", text)
    return bool(MATH_IN_MARKDOWN.search(text))


def jupyter_book_command() -> list[str]:
    beside = Path(sys.executable).with_name("jupyter-book")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("jupyter-book")
    if found:
        return [found]
    return [sys.executable, "-c", "from jupyter_book.cli.main import main; main()"]


@dataclass
class Build:
    returncode: int
    log: str

    def tail(self) -> str:
        return "\n".join(self.log.splitlines()[-LOG_TAIL_LINES:])


@pytest.fixture(scope="session")
def book() -> Build:
    """Build the book once; fail (with the end of the build log) if the build fails or warns."""
    BUILD.mkdir(exist_ok=True)
    env = dict(os.environ)
    command = [*jupyter_book_command(), "build", str(REPO), "-W", "--keep-going", "--all"]
    completed = subprocess.run(command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, check=False)
    BUILD_LOG.write_text(completed.stdout, encoding="utf-8")
    build = Build(completed.returncode, completed.stdout)
    if build.returncode != 0:
        pytest.fail(f"jupyter-book build failed (exit {build.returncode}); full log in {BUILD_LOG}; "
                    f"last {LOG_TAIL_LINES} lines:\n{build.tail()}", pytrace=False)
    return build


def test_book_builds(book: Build) -> None:
    assert book.returncode == 0, book.tail()
    assert not SPHINX_PROBLEM.search(book.log), f"the build printed warnings:\n{book.tail()}"
    missing = [page for page in toc_pages() if not (HTML / f"{page}.html").is_file()]
    assert not missing, f"TOC pages without an HTML file in {HTML}: {missing}"
    repository = yaml.safe_load((REPO / "_config.yml").read_text(encoding="utf-8"))["repository"]["url"]
    for page in toc_pages():
        html = (HTML / f"{page}.html").read_text(encoding="utf-8")
        for what, marker in (("download button", "btn-download-source-button"),
                             ("repository button", f'href="{repository}"'),
                             ("issues button", f'href="{repository}/issues/new')):
            assert marker in html, f"{page}.html has no {what} ({marker!r})"


class _CodeBlocks(HTMLParser):
    """The text of every code block of a built page: each ``<pre>`` inside a
    ``div.highlight``, and whether it is a notebook cell's output (inside a ``div.output``
    or ``div.cell_output``)."""

    VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta",
            "source", "track", "wbr"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.open: list[tuple[str, set[str]]] = []
        self.blocks: list[tuple[str, bool]] = []
        self._text: list[str] | None = None
        self._output = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag in self.VOID:
            return
        self.open.append((tag, set((dict(attrs).get("class") or "").split())))
        around = set().union(*(classes for _, classes in self.open[:-1]))
        if tag == "pre" and self._text is None and "highlight" in around:
            self._text, self._output = [], bool(around & {"output", "cell_output"})

    def handle_endtag(self, tag: str) -> None:
        while self.open and self.open.pop()[0] != tag:
            pass
        if tag == "pre" and self._text is not None:
            self.blocks.append(("".join(self._text), self._output))
            self._text = None

    def handle_data(self, data: str) -> None:
        if self._text is not None:
            self._text.append(data)


def code_blocks(page_html: str) -> list[tuple[str, bool]]:
    """(text, is a cell's output) of every code block of one built page, in page order."""
    parser = _CodeBlocks()
    parser.feed(page_html)
    parser.close()
    return parser.blocks


def wide_code_lines(html_folder: Path, width: int = CODE_WIDTH) -> tuple[list[str], int]:
    """Every line wider than ``width`` in the code the built book shows, as
    ``page: N characters: <the line's start>``, and the number of code blocks read."""
    wide, read = [], 0
    for page in toc_pages():
        shown = [text for text, output in
                 code_blocks((html_folder / f"{page}.html").read_text(encoding="utf-8"))
                 if not output]
        read += len(shown)
        wide += [f"{page}: {len(line)} characters: {line.strip()[:60]}"
                 for text in shown for line in map(str.rstrip, text.splitlines())
                 if len(line) > width]
    return wide, read


def test_code_fits_the_column(book: Build) -> None:
    """No line of code the book shows is wider than :data:`CODE_WIDTH` characters.

    Code is every code block of every TOC page: the package's and the tests' code included
    with ``literalinclude``, the fenced blocks of the chapters, and the notebooks' code
    cells (the hidden ones too, which a click shows). Cell outputs are left out: they are
    text the code prints (tables, summaries, the report), and rewrapping them would change
    what nbval compares; some are wider than the column and scroll inside their box.
    """
    wide, read = wide_code_lines(HTML)
    assert read > 0, f"no code block found in {HTML}: has the theme's markup changed?"
    assert not wide, (f"{len(wide)} lines of code wider than {CODE_WIDTH} characters:\n"
                      + "\n".join(wide))


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args) -> None:  # noqa: A002 - the base class's signature
        pass


@pytest.fixture(scope="module")
def server(book: Build):
    """``_build/html`` over HTTP on a free port of 127.0.0.1; yields the base URL."""
    handler = functools.partial(_QuietHandler, directory=str(HTML))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(timeout=10)


WAIT_FOR_IMAGES = """
async () => {
  const images = Array.from(document.images);
  await Promise.all(images.map((img) => {
    img.loading = "eager";
    if (img.complete) return null;
    return new Promise((resolve) => {
      img.addEventListener("load", resolve, {once: true});
      img.addEventListener("error", resolve, {once: true});
      setTimeout(resolve, 10000);
    });
  }));
  return images.filter((img) => !(img.complete && img.naturalWidth > 0)).map((img) => img.currentSrc || img.src);
}
"""

CODE_SCROLLING_SIDEWAYS = """
() => Array.from(document.querySelectorAll("div.highlight pre"))
  .filter((pre) => !pre.closest(".cell_output") && pre.scrollWidth > pre.clientWidth + 1)
  .map((pre) => pre.textContent.split("\\n").reduce((a, b) => (b.length > a.length ? b : a), "").slice(0, 60))
"""
"""The code blocks (not cell outputs) wider than their box on the page, each by its longest line's start."""

MATH_REPORT = """
async () => {
  if (window.MathJax) await MathJax.startup.promise;
  const math = Array.from(document.querySelectorAll(".math"));
  return {
    containers: document.querySelectorAll("mjx-container").length,
    errors: Array.from(document.querySelectorAll("mjx-merror")).map((node) => node.textContent),
    untypeset: math.filter((node) => !node.querySelector("mjx-container"))
                   .map((node) => node.textContent.slice(0, 80)),
  };
}
"""


def test_pages_render_in_browser(server: str) -> None:
    chromium = find_chromium()
    if chromium is None or not chromium.exists():
        pytest.fail(f"no browser for the check ({chromium or ', '.join(BROWSERS) + ' on PATH'}): "
                    "apt-get install chromium (Debian), install Google Chrome, or set ACTEACH_CHROMIUM",
                    pytrace=False)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is not installed: pip install playwright", pytrace=False)

    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    current = {"page": "(none)"}

    def report(kind: str, text: str) -> None:
        problems.append(f"{current['page']}: {kind}: {text}")

    def local_only(route) -> None:
        if route.request.url.startswith(server + "/"):
            route.continue_()
        else:
            report("request outside the book", route.request.url)
            route.abort()

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(chromium), args=CHROMIUM_ARGS)
        try:
            context = browser.new_context(viewport={"width": 1280, "height": 900})
            context.route("**/*", local_only)
            page = context.new_page()
            page.set_default_timeout(PAGE_TIMEOUT_MS)
            page.on("console", lambda message: report("console error", message.text)
                    if message.type == "error" else None)
            page.on("pageerror", lambda error: report("page error", str(error)))
            page.on("requestfailed", lambda request: report("request failed",
                                                            f"{request.url} ({request.failure})"))
            for name in toc_pages():
                current["page"] = name
                response = page.goto(f"{server}/{name}.html", wait_until="load")
                if response is None or response.status != 200:
                    report("HTTP status", str(None if response is None else response.status))
                    continue
                # Sphinx loads MathJax only on pages with math.
                if page.evaluate("() => document.querySelector('script[src*=\"mathjax\"]') !== null"):
                    page.wait_for_function("window.MathJax && MathJax.startup && MathJax.startup.promise")
                math = page.evaluate(MATH_REPORT)
                if source_has_math(name) and math["containers"] == 0:
                    report("math", "the source has math but no equation was typeset (no mjx-container)")
                for error in math["errors"]:
                    report("TeX error", error)
                for text in math["untypeset"]:
                    report("math not typeset", text)
                for source in page.evaluate(WAIT_FOR_IMAGES):
                    report("image not loaded", source)
                for line in page.evaluate(CODE_SCROLLING_SIDEWAYS):
                    report("code scrolls sideways in a 1280-pixel window", line)
                page.screenshot(path=str(SCREENSHOTS / f"{name.replace('/', '-')}.png"), full_page=True)
        finally:
            browser.close()

    assert not problems, "problems in the rendered book:\n" + "\n".join(problems)


def test_the_browser_is_found_where_each_system_puts_it(tmp_path, monkeypatch):
    monkeypatch.delenv("ACTEACH_CHROMIUM", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    assert find_chromium() is None
    for name in ("google-chrome", "chromium-browser"):  # Google's package, then Ubuntu's
        (tmp_path / name).write_text("#!/bin/sh\n")
        (tmp_path / name).chmod(0o755)
    assert find_chromium() == tmp_path / "chromium-browser"
    monkeypatch.setenv("ACTEACH_CHROMIUM", "/opt/chrome/chrome")
    assert find_chromium() == Path("/opt/chrome/chrome")
