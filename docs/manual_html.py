"""MkDocs hooks for the manual's HTML (``docs/mkdocs.yml``, ``make manual``).

The pages are written for a repository host's view first: GitHub's heading
anchors (``settings.md#material--fixed-function``, which the add-on's
help buttons open) and links to files beside the manual (``../dev/``,
``../../bench/results/``, the README).  Here the anchors are made GitHub's
too, a link that leaves ``docs/manual/`` becomes its text and the file's
path in the source (the installed extension has no such file), and
``SOURCES`` records a digest of everything the HTML is built from, so a
test can tell the committed HTML from a stale one without MkDocs.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parent
MANUAL = DOCS / "manual"
ROOT = DOCS.parent
#: The built HTML, as the extension ships it.
SITE = ROOT / "manual"
#: The digest of the sources, written into the built HTML.
SOURCES = "SOURCES.sha256"
FENCE = re.compile(r"^```.*?^```[ \t]*$", re.M | re.S)
LINK = re.compile(r"(?<!!)\[(?P<text>(?:[^\]\[]|\[[^\]]*\])*)\]\((?P<target>[^)\s]+)\)")


def slug(heading: str, separator: str = "-") -> str:
    """GitHub's anchor for a heading's text: lower case, punctuation but
    '-' and '_' dropped, each space a '-' (``tests/test_docs.slug``)."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", separator)


def sources_digest(root: Path = ROOT) -> str:
    """The SHA-256 of every file the HTML is built from (in the checkout at
    ``root``), by path and content."""
    docs = root / "docs"
    digest = hashlib.sha256()
    pages = sorted(p for p in (docs / "manual").rglob("*") if p.is_file())
    files = [docs / "mkdocs.yml", docs / "manual_html.py", *pages]
    for file in files:
        digest.update(file.relative_to(root).as_posix().encode() + b"\0" + file.read_bytes() + b"\0")
    return digest.hexdigest()


def _outside(match: re.Match, page_dir: Path) -> str:
    target = match.group("target")
    path = target.partition("#")[0]
    if not path or "://" in target or target.startswith("mailto:"):
        return match.group(0)
    file = (page_dir / path).resolve()
    if file.is_relative_to(MANUAL):
        return match.group(0)
    source = file.relative_to(ROOT).as_posix()
    if match.group("text").strip("`") in (path, source):  # the text is the path already
        return f"`{source}` (in the source)"
    return f"{match.group('text')} (`{source}` in the source)"


def on_config(config):
    """GitHub's anchors, so a page's links and the add-on's sections hold
    on both."""
    config.mdx_configs.setdefault("toc", {})["slugify"] = slug
    return config


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Links out of the manual as text naming the file; code left alone."""
    page_dir = (MANUAL / page.file.src_uri).parent
    parts, last = [], 0
    for fence in FENCE.finditer(markdown):
        parts.append(LINK.sub(lambda m: _outside(m, page_dir), markdown[last:fence.start()]))
        parts.append(fence.group(0))
        last = fence.end()
    parts.append(LINK.sub(lambda m: _outside(m, page_dir), markdown[last:]))
    return "".join(parts)


def on_post_build(config) -> None:
    """Nothing dated (the sitemap, the home page's build-date comment: a
    rebuild of the same sources writes the same files), each font once (WOFF2, which every browser of Blender's
    platforms reads: the theme's older formats would treble the zip's
    share of the manual), and the digest of the sources."""
    site = Path(config.site_dir)
    for name in ("sitemap.xml", "sitemap.xml.gz", "404.html"):
        (site / name).unlink(missing_ok=True)
    home = site / "index.html"
    home.write_text(re.sub(r"\n<!--\nMkDocs version : .*?-->\n?", "\n", home.read_text(), flags=re.S))
    for font in (site / "css" / "fonts").glob("*"):
        if font.suffix in (".eot", ".svg", ".ttf", ".woff"):
            font.unlink()
    (site / SOURCES).write_text(sources_digest() + "\n")
