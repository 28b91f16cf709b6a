"""The manual as HTML (``manual/``, built by ``make manual`` from
``docs/manual/``): built from the sources as they are, one page per source,
and shipped in the extension's zip, which the add-on opens it from (its
addresses: ``tests/test_docs.py``, the help buttons and Online Manual)."""

from __future__ import annotations

import re
import shutil
import sys
import zipfile

import pytest

from conftest import ROOT
from devtools import harness

sys.path.insert(0, str(ROOT / "docs"))
import manual_html

SOURCES = ROOT / "docs" / "manual"
HTML = ROOT / "manual"


def test_the_committed_html_is_built_from_the_sources_as_they_are():
    """The digest ``make manual`` wrote is that of the sources now: a page,
    a picture, the configuration or the hooks changed since is caught."""
    written = (HTML / manual_html.SOURCES).read_text().strip()
    assert written == manual_html.sources_digest(), \
        "manual/ was built from other sources than docs/manual/ now: run make manual and commit manual/"


def test_the_digest_changes_with_a_page(tmp_path):
    copy = tmp_path / "checkout"
    for path in ("docs/mkdocs.yml", "docs/manual_html.py"):
        (copy / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / path, copy / path)
    shutil.copytree(SOURCES, copy / "docs" / "manual")
    assert manual_html.sources_digest(copy) == manual_html.sources_digest()
    page = copy / "docs" / "manual" / "settings.md"
    page.write_text(page.read_text().replace("Fixed Function", "Fixed  Function", 1))
    assert manual_html.sources_digest(copy) != manual_html.sources_digest()


def test_every_page_has_its_html_with_its_pictures():
    pages = {p.stem for p in SOURCES.glob("*.md")}
    assert pages == {p.stem for p in HTML.glob("*.html")}
    for stem in pages:
        html = (HTML / f"{stem}.html").read_text()
        for picture in re.findall(r'<img [^>]*src="([^"]+)"', html):
            assert (HTML / picture).is_file(), (stem, picture)


def test_the_zip_ships_the_html(tmp_path):
    try:
        harness.extension_tool()
    except RuntimeError as error:
        pytest.skip(str(error))
    with zipfile.ZipFile(harness.build_zip(tmp_path)) as archive:
        shipped = {name: archive.read(name) for name in archive.namelist() if name.startswith("manual/")}
    built = {p.relative_to(ROOT).as_posix(): p.read_bytes() for p in HTML.rglob("*") if p.is_file()}
    assert "manual/index.html" in built and "manual/img/models.png" in built
    assert shipped == built
