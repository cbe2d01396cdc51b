"""Check every internal link of the built site: each relative ``href``/``src`` names a file that
exists, and each ``#fragment`` an ``id`` in its target page.

Sphinx's own ``linkcheck`` builder checks external links (over the network, which the build
does not have) and only lists local ones without opening them, so this walk over the HTML is
written here with the standard library's parser.

Usage: ``python docs/check_links.py [docs/_build/html]``; exit 1 and one line per broken link.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name"):
                self.ids.add(value)
            elif name in ("href", "src") and not (tag == "link" and "://" in value):
                self.links.append(value)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8", errors="replace"))
    return page


def broken_links(site: Path) -> list[str]:
    """The broken internal links of the HTML pages under ``site``, as "page: link (why)"."""
    pages = {path.resolve(): _parse(path) for path in sorted(site.rglob("*.html"))}
    broken = []
    for path, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("mailto:", "javascript:")):
                continue  # external
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if target.is_dir():
                target = target / "index.html"
            where = f"{path.relative_to(site.resolve())}: {link}"
            if not target.exists():
                broken.append(f"{where} (no such file)")
            elif parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    broken.append(f"{where} (no id {parts.fragment!r} there)")
    return broken


def main(argv: list[str]) -> int:
    site = Path(argv[0] if argv else Path(__file__).parent / "_build" / "html")
    if not (site / "index.html").exists():
        print(f"check_links: no built site at {site} (run make docs)", file=sys.stderr)
        return 2
    broken = broken_links(site)
    for line in broken:
        print(line)
    count = sum(1 for _ in site.rglob("*.html"))
    print(f"check_links: {count} pages, {len(broken)} broken internal links", file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
