#!/usr/bin/env python3
"""Checks the internal links of the guide and the README.

1. Markdown: every relative link or image in README.md and docs/src/*.md points at a file or
   folder that exists (anchors are checked in step 2, where mdBook has made the ids).
2. HTML (when docs/book/ holds a build, `mdbook build docs`): every relative href and src of every
   page resolves, either to a file of the built book (a folder counts when it has index.html) or,
   for the guide's links into the repository (reports, figures, scripts), to a file or folder of
   the repository; every `#anchor` names an id of its target page. A page that still shows an
   mdBook directive (`{{#include ...}}` left unexpanded) is an error too.

3. The README's Rust example is, line for line, the visible part of a block in
   docs/src/extending.md, which `mdbook test` compiles and runs; so the README's copy is tested too.

External links (http:, https:, mailto:) are not fetched: CI has no network for them.

usage: scripts/check_links.py [--markdown-only]    exit 1 on a broken link, naming page and target
"""
import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BOOK = DOCS / "book"
# [text](target) and ![alt](target), target up to the first space or closing parenthesis;
# code spans and fenced blocks are removed first, so examples in them are not links.
MD_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")


def external(target: str) -> bool:
    return bool(urlsplit(target).scheme) or target.startswith("//")


def markdown_errors() -> list[str]:
    errors = []
    pages = [ROOT / "README.md", *sorted((DOCS / "src").glob("**/*.md"))]
    for page in pages:
        text = CODE_SPAN.sub("", FENCE.sub("", page.read_text(encoding="utf-8")))
        for target in MD_LINK.findall(text):
            if external(target) or target.startswith("#"):
                continue
            path = unquote(urlsplit(target).path)
            if not (page.parent / path).exists():
                errors.append(f"{page.relative_to(ROOT)}: link to missing {target}")
    return errors


class Page(HTMLParser):
    """Collects a page's ids and its relative href/src targets."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("id", "name") and value:
                self.ids.add(value)
            if name in ("href", "src") and value and not external(value):
                self.links.append(value)


def parse(path: Path, cache: dict) -> Page:
    if path not in cache:
        page = Page()
        page.feed(path.read_text(encoding="utf-8", errors="replace"))
        cache[path] = page
    return cache[path]


def html_errors() -> list[str]:
    errors = []
    cache: dict = {}
    pages = sorted(BOOK.glob("**/*.html"))
    for path in pages:
        rel = path.relative_to(BOOK)
        if "{{#" in path.read_text(encoding="utf-8", errors="replace"):
            errors.append(f"book/{rel}: an mdBook directive was left unexpanded")
        for link in parse(path, cache).links:
            parts = urlsplit(link)
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if target.is_dir() and (target / "index.html").exists():
                target = target / "index.html"
            if not target.exists():
                where = "book" if target.is_relative_to(BOOK) else "repository"
                errors.append(f"book/{rel}: link to missing {link} (not in the {where})")
                continue
            if parts.fragment and target.suffix == ".html" and target.is_relative_to(BOOK):
                if unquote(parts.fragment) not in parse(target, cache).ids:
                    errors.append(f"book/{rel}: no id '{parts.fragment}' in {target.relative_to(BOOK)}")
    if not pages:
        errors.append("docs/book/ holds no HTML: run `mdbook build docs` first")
    return errors


RUST_BLOCK = re.compile(r"^```rust[^\n]*\n(.*?)^```", re.M | re.S)


def readme_example_errors() -> list[str]:
    def visible(block: str) -> str:
        return "\n".join(l for l in block.splitlines() if l != "#" and not l.startswith("# "))

    tested = [visible(b) for b in RUST_BLOCK.findall((DOCS / "src" / "extending.md").read_text())]
    errors = []
    for block in RUST_BLOCK.findall((ROOT / "README.md").read_text()):
        if visible(block) not in tested:
            errors.append("README.md: a Rust example that no block of docs/src/extending.md (run by mdbook test) shows")
    return errors


def main() -> int:
    errors = markdown_errors() + readme_example_errors()
    checked = "README.md and docs/src"
    if "--markdown-only" not in sys.argv[1:]:
        errors += html_errors()
        checked += " and the built book"
    for e in errors:
        print(e, file=sys.stderr)
    if errors:
        print(f"check_links: {len(errors)} error(s)", file=sys.stderr)
        return 1
    print(f"check_links: no broken internal links in {checked}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
