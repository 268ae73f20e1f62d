"""Generated blocks of the docs: the lines between ``<!-- name -->`` and ``<!-- /name -->`` in README.md or docs/*.md.

A block may sit in several pages (README's results at a glance and docs/results.md hold the same table); writing it
rewrites it in every page that has its markers, with links made relative to each page. The ci/*_table.py scripts and
bench/results.py write their tables through here.
"""

from __future__ import annotations

import argparse
import glob
import os
from collections.abc import Callable

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")


def pages(root: str = ROOT) -> list[str]:
    """README.md and every docs/*.md page, in that order."""
    found = [os.path.join(root, "README.md")] + sorted(glob.glob(os.path.join(root, "docs", "*.md")))
    return [path for path in found if os.path.exists(path)]


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name} -->", f"<!-- /{name} -->"


def block_lines(text: str, begin: str, end: str) -> list[str]:
    """The lines between the markers in a page's text."""
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n").splitlines()


def pages_with(name: str, root: str = ROOT) -> list[str]:
    """The pages holding block ``name`` (both markers)."""
    begin, end = markers(name)
    holding = []
    for path in pages(root):
        with open(path) as handle:
            text = handle.read()
        if begin in text and end in text:
            holding.append(path)
    return holding


def read(name: str, root: str = ROOT) -> list[str]:
    """Block ``name``'s lines, from the first page holding it."""
    found = pages_with(name, root)
    if not found:
        raise SystemExit(f"no page of {root} (README.md, docs/*.md) has a {' ... '.join(markers(name))} block")
    with open(found[0]) as handle:
        return block_lines(handle.read(), *markers(name))


def read_all(name: str, root: str = ROOT) -> dict[str, list[str]]:
    """Block ``name``'s lines in every page holding it (path -> lines)."""
    out = {}
    for path in pages_with(name, root):
        with open(path) as handle:
            out[path] = block_lines(handle.read(), *markers(name))
    return out


def write(name: str, lines: list[str], root: str = ROOT, links_from: str | None = None) -> list[str]:
    """Replace block ``name`` in every page holding it; returns those pages.

    ``links_from``: the directory (relative to ``root``) the lines' relative links were written for, e.g. ``bench/x``
    for a table whose links read ``../y/z.csv``; each page gets them relative to itself.
    """
    found = pages_with(name, root)
    if not found:
        raise SystemExit(
            f"no page of {root} (README.md, docs/*.md) has a {' ... '.join(markers(name))} block to replace"
        )
    begin, end = markers(name)
    for path in found:
        body = "\n".join(lines)
        if links_from is not None:
            body = relink(body, os.path.join(root, links_from), os.path.dirname(path))
        with open(path) as handle:
            text = handle.read()
        head, rest = text.split(begin, 1)
        text = head + begin + "\n" + body + "\n" + end + rest.split(end, 1)[1]
        with open(path, "w") as handle:
            handle.write(text)
    return found


def relink(body: str, written_for: str, page_dir: str) -> str:
    """Markdown links ``](relative)`` written for directory ``written_for``, made relative to ``page_dir``."""
    out, rest = [], body
    while "](" in rest:
        head, rest = rest.split("](", 1)
        target, sep, tail = rest.partition(")")
        if sep and not target.startswith(("http://", "https://", "#", "/")):
            path, hash_, anchor = target.partition("#")
            path = os.path.relpath(os.path.normpath(os.path.join(written_for, path)), page_dir).replace(os.sep, "/")
            target = path + hash_ + anchor
        out.append(head + "](" + target + sep)
        rest = tail
    return "".join(out) + rest


def main(description: str, name: str, make_lines: Callable[[], list[str]]) -> int:
    """``--write``: replace block ``name`` wherever it is with ``make_lines()``; else print the lines."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--write", action="store_true", help="replace the block in the pages holding it")
    args = parser.parse_args()
    lines = make_lines()
    if not args.write:
        print("\n".join(lines))
        return 0
    for path in write(name, lines):
        print(f"wrote {len(lines) - 2} rows to {os.path.relpath(path, ROOT)}")
    return 0
