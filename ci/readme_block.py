"""A generated block of README.md between two HTML-comment markers: read it, or print / rewrite it (the ci/*_table.py scripts)."""

import argparse
import os
from typing import Callable

README = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "README.md")


def block_lines(text: str, begin: str, end: str) -> list[str]:
    """The lines between the markers in README text."""
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n").splitlines()


def main(description: str, begin: str, end: str, make_lines: Callable[[], list[str]]) -> int:
    """``--write``: replace the block in README.md with ``make_lines()``; else print them."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--write", action="store_true", help=f"replace the table in {README}")
    args = parser.parse_args()
    lines = make_lines()
    if not args.write:
        print("\n".join(lines))
        return 0
    with open(README) as handle:
        text = handle.read()
    if begin not in text or end not in text:
        raise SystemExit(f"{README}: no {begin} ... {end} block to replace")
    head, rest = text.split(begin, 1)
    text = head + begin + "\n" + "\n".join(lines) + "\n" + end + rest.split(end, 1)[1]
    with open(README, "w") as handle:
        handle.write(text)
    print(f"wrote {len(lines) - 2} rows to {README}")
    return 0
