"""The docs stay true: every relative link resolves, every generated table is current, and every page's examples marked
``<!-- test -->`` run as written.

A code block right after a ``<!-- test -->`` line runs verbatim in a fresh directory that has the repository's
``tune_configs/``, ``tests/`` and ``bench/`` in it (as a clone's root has): ```` ```python ```` with this
interpreter, ```` ```bash ```` with ``bash -e`` and this virtualenv's ``bin/`` first on PATH.
``<!-- test: rllib -->`` marks one that trains an RLlib algorithm (the ``rllib`` marker, like the other tests that
do).
"""

from __future__ import annotations

import glob
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAGES = [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))
DOCS = [page for page in PAGES if os.sep + "docs" + os.sep in page]
BLOCK = re.compile(r"^<!-- test(?:: (?P<mark>\w+))? -->\n```(?P<lang>python|bash)\n(?P<code>.*?)^```", re.S | re.M)
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _examples():
    for page in PAGES:
        with open(page) as handle:
            text = handle.read()
        for number, match in enumerate(BLOCK.finditer(text)):
            marks = [pytest.mark.rllib] if match["mark"] == "rllib" else []
            yield pytest.param(
                page, match["lang"], match["code"], id=f"{os.path.relpath(page, ROOT)}#{number}", marks=marks
            )


EXAMPLES = list(_examples())


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors of a Markdown page."""
    anchors = set()
    for heading in re.findall(r"^#+ (.+)$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        anchors.add(slug)
    return anchors


def test_every_docs_page_has_an_example_a_test_runs():
    assert DOCS, "no docs/*.md pages"
    with_example = {param.values[0] for param in EXAMPLES}
    missing = [os.path.relpath(page, ROOT) for page in DOCS if page not in with_example]
    assert not missing, f"pages without a <!-- test --> example: {missing}"


def test_every_relative_link_resolves():
    """Files and directories exist; a #fragment names a heading of the linked Markdown page."""

    broken = []
    # The docs, bench/RESULTS.md (the index) and every experiment page it lists.
    for page in (
        PAGES
        + [os.path.join(ROOT, "bench", "RESULTS.md")]
        + sorted(glob.glob(os.path.join(ROOT, "bench", "*", "README.md")))
    ):
        with open(page) as handle:
            text = handle.read()
        text = re.sub(r"```.*?```", "", text, flags=re.S)  # links inside code blocks are code
        for match in LINK.finditer(text):
            target = match.group(1) or match.group(2)
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, fragment = target.partition("#")
            resolved = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
            if not os.path.exists(resolved):
                broken.append(f"{os.path.relpath(page, ROOT)}: {target} (no such file)")
            elif fragment and resolved.endswith(".md"):
                with open(resolved) as handle:
                    if fragment not in _anchors(handle.read()):
                        broken.append(f"{os.path.relpath(page, ROOT)}: {target} (no such heading)")
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_the_readme_links_every_docs_page():
    with open(PAGES[0]) as handle:
        readme = handle.read()
    unlinked = [os.path.relpath(page, ROOT) for page in DOCS if f"(docs/{os.path.basename(page)}" not in readme]
    assert not unlinked, f"README.md does not link {unlinked}"


def test_the_configuration_reference_is_current():
    import importlib.util

    spec = importlib.util.spec_from_file_location("config_reference", os.path.join(ROOT, "ci", "config_reference.py"))
    reference = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(reference)
    written = reference.written()
    assert written, "no page holds the config-reference block"
    for page, lines in written.items():
        assert lines == reference.table_lines(), f"{page} is stale: run python ci/config_reference.py --write"


@pytest.mark.parametrize("page, lang, code", EXAMPLES)
def test_example_runs(page, lang, code, tmp_path):
    for name in ("tune_configs", "tests", "bench"):
        os.symlink(os.path.join(ROOT, name), tmp_path / name)
    command = [sys.executable, "-c", code] if lang == "python" else ["bash", "-e", "-c", code]
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    proc = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (
        f"{os.path.relpath(page, ROOT)} example failed:\n{code}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    )
