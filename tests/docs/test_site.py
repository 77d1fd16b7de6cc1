"""The documentation site: built offline and strict, every link resolves, every public object
of the API packages is in the reference with its docstring, and each command's --help is the
command reference.

`make test` builds the site first (`make docs`) and hands its folder over as
``SKYSENSE_SITE_DIR``; run alone, this file builds it once into a temporary folder (about 20 s).
The build itself is strict (mkdocs.yml): a broken link or anchor between pages, a page missing
from the nav or a docstring griffe cannot parse already fails it. The tests here check what
strict mode does not: the rendered HTML (API pages, the generated command reference, assets),
the README's links, and that nothing is loaded from the network.
"""

from __future__ import annotations

import html
import json
import os
import re
import subprocess
import sys
from functools import cache
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: the packages whose public API the reference must show (issue 26)
API_PACKAGES = ("inference", "geometry", "metrics", "datasets", "training", "sim", "formats")

pytest.importorskip("mkdocs")
griffe = pytest.importorskip("griffe")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("SKYSENSE_SITE_DIR")
    if given:
        path = Path(given)
        if not path.is_absolute():
            path = ROOT / path
        if (path / "index.html").is_file():
            return path
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stderr[-3000:]}"
    return out


class _Page(HTMLParser):
    """The ids, the links and the loaded resources of one HTML page, and its text."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []      # <a href>
        self.loads: list[str] = []      # what the browser fetches: script, link, img, iframe
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
        for key in ("src", "href") if tag in ("script", "link", "img", "iframe", "source") else ():
            if key in a:
                self.loads.append(a[key])

    def handle_data(self, data: str) -> None:
        self.text.append(data)


@cache
def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def _words(text: str) -> str:
    return " ".join(text.split())


def _pages(site: Path) -> list[Path]:
    return sorted(site.rglob("*.html"))


def test_offline_nothing_from_the_network(site: Path) -> None:
    """No page loads a script, stylesheet, font or image from elsewhere; the CSS imports none;
    the search index is inlined for file:// (the offline plugin)."""
    remote = {(p.relative_to(site).as_posix(), u) for p in _pages(site) for u in _parse(p).loads
              if urlsplit(u).scheme in ("http", "https") or u.startswith("//")}
    assert remote == set()
    for css in site.rglob("*.css"):
        assert not re.search(r"(url\(|@import)\s*['\"]?(https?:)?//", css.read_text("utf-8")), css
    assert (site / "search" / "search_index.js").read_text("utf-8").startswith("var __index")
    assert (site / "assets" / "iframe-worker" / "shim.js").is_file()


def test_every_internal_link_resolves(site: Path) -> None:
    """Every relative href and src of every page names a file of the site, and its #anchor an
    id on that page (the API pages' cross-references and the generated pages included)."""
    broken = []
    for path in _pages(site):
        if path.name == "404.html":  # a web server's error page: its links are root-absolute
            continue
        page = _parse(path)
        for url in page.links + page.loads:
            parts = urlsplit(url)
            if parts.scheme or url.startswith(("//", "mailto:")):
                continue
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if not target.exists():
                broken.append(f"{path.relative_to(site)}: {url}")
            elif parts.fragment and target.suffix == ".html" and \
                    unquote(parts.fragment) not in _parse(target).ids:
                broken.append(f"{path.relative_to(site)}: {url} (no such anchor)")
    assert broken == []


def _readme_links() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    text = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)  # links in code are not links
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_readme_links_resolve(site: Path) -> None:
    """The README's relative links name files of the checkout; a link into docs/ with an anchor
    names an id of that page as the site renders it."""
    links = _readme_links()
    assert any(link.startswith("docs/") for link in links)
    broken = []
    for link in links:
        parts = urlsplit(link)
        if parts.scheme:
            continue
        target = ROOT / unquote(parts.path)
        if not target.exists():
            broken.append(link)
        elif parts.fragment:
            rel = target.relative_to(ROOT / "docs").with_suffix(".html")
            if parts.fragment not in _parse(site / rel).ids:
                broken.append(f"{link} (no such anchor)")
    assert broken == []


def test_readme_is_short() -> None:
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 250


@cache
def _public_objects() -> list[griffe.Object]:
    """Every public module, class, function and method defined in the API packages (aliases,
    i.e. re-exports, are found where they are defined)."""
    loader = griffe.GriffeLoader(search_paths=[str(ROOT / "src")],
                                 docstring_parser=griffe.Parser.google)
    found: list[griffe.Object] = []

    def walk(obj: griffe.Object) -> None:
        for member in obj.members.values():
            if member.is_alias or member.name.startswith("_"):
                continue
            if member.is_module or member.is_class or member.is_function:
                found.append(member)
            if member.is_module or member.is_class:
                walk(member)

    for name in API_PACKAGES:
        package = loader.load(f"skysense.{name}")
        found.append(package)
        walk(package)
    return found


def _plain(text: str) -> str:
    """Words without markdown's code and emphasis marks or Sphinx roles, which the page renders
    as formatting (or, for roles, as text), so a docstring and its rendering compare equal."""
    text = re.sub(r"\[([^\]]*)\]\[[^\]]*\]", r"\1", text)   # [text][ref] cross-references
    return _words(re.sub(r"`+|\*+|:(func|class|mod|meth|attr|data|obj):", "", text))


def _first_sentence(docstring: str) -> str:
    """The docstring's first line, plain."""
    return _plain(docstring.strip().splitlines()[0])


def test_api_reference_has_every_public_object_with_its_docstring(site: Path) -> None:
    objects = _public_objects()
    assert len(objects) > 500  # the packages hold about 700: a broken walk finds few
    missing, undocumented, no_text = [], [], []
    texts: dict[str, str] = {}
    for obj in objects:
        package = obj.path.split(".")[1]
        page_path = site / "api" / f"{package}.html"
        page = _parse(page_path)
        if obj.path not in page.ids:
            missing.append(obj.path)
            continue
        if obj.docstring is None or not obj.docstring.value.strip():
            undocumented.append(obj.path)
            continue
        if package not in texts:
            texts[package] = _plain(html.unescape("".join(page.text)))
        if _first_sentence(obj.docstring.value) not in texts[package]:
            no_text.append(obj.path)
    assert missing == [], f"not in the API reference: {missing}"
    assert no_text == [], f"docstring not rendered: {no_text}"
    # methods whose docstring says nothing a reader needs (nn.Module.forward) may go without
    assert [p for p in undocumented if not p.endswith(".forward")] == [], undocumented


def test_command_reference_is_each_commands_own_help(site: Path) -> None:
    """cli.html is generated from the click commands: every command's whole ``--help`` text is
    on the page as click prints it, so the page and ``--help`` cannot say different things."""
    # the help texts from a fresh interpreter, as the site build made them: in this worker an
    # earlier test may have left a command registered or a module patched
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); from pages import help_texts; "
            "print(json.dumps(help_texts()))")
    done = subprocess.run([sys.executable, "-c", code, str(ROOT / "docs" / "_hooks")],
                          capture_output=True, text=True, check=True, cwd=ROOT)
    helps = [tuple(pair) for pair in json.loads(done.stdout)]
    page = _parse(site / "cli.html")
    text = html.unescape("".join(page.text))
    assert len(helps) > 15 and any(p == "skysense data split" for p, _ in helps)
    missing = [p for p, h in helps if h.strip() not in text]
    assert missing == []
    assert any("--group-by" in h for p, h in helps if p == "skysense data split")


def test_tutorial_page_is_the_script(site: Path) -> None:
    """The tutorial page is made from docs/tutorial.py: each of its code lines is on the page."""
    text = html.unescape("".join(_parse(site / "tutorial.html").text))
    script = (ROOT / "docs" / "tutorial.py").read_text(encoding="utf-8")
    code = [ln for ln in script.splitlines() if ln.strip() and not ln.startswith("#")]
    assert len(code) > 20
    assert [ln for ln in code if ln.strip() not in text] == []
    assert (site / "tutorial.py").read_text(encoding="utf-8") == script


def test_guide_pages_with_figures_have_them(site: Path) -> None:
    """Figures are in the site (copied, not linked elsewhere) and have alt text."""
    imgs = re.findall(r"<img[^>]*>", (site / "measured" / "segmentation.html").read_text("utf-8"))
    assert imgs and all('alt="' in tag and 'alt=""' not in tag for tag in imgs)
    assert (site / "img" / "train_curve.png").is_file()
