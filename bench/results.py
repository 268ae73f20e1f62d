"""Write one benchmark's section of bench/RESULTS.md, keeping the other sections."""

from __future__ import annotations

import glob
import os
import platform
import re
import subprocess
import sys
from datetime import datetime, timezone

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "RESULTS.md")
HEADER = "# Benchmark results\n\nEach section is rewritten by the script named in it; the others are kept.\n"


def machine(threads: int | None = None) -> str:
    """One line describing this machine: CPU model, cores, Python, torch.

    ``threads``: the torch intra-op threads the measured processes ran with, when a bench set them
    (default: this process's count, i.e. torch's own).
    """
    cpu = platform.processor() or "unknown CPU"
    flags: set[str] = set()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name") and cpu == (platform.processor() or "unknown CPU"):
                    cpu = line.split(":", 1)[1].strip()
                elif line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    break
    except OSError:
        pass
    isa = (
        "AVX-512 and AMX"
        if "amx_tile" in flags
        else "AVX-512"
        if "avx512f" in flags
        else "AVX2, no AVX-512"
        if "avx2" in flags
        else None
    )
    cpu += f" ({isa})" if isa else ""
    try:
        import torch

        torch_version = f", torch {torch.__version__} ({threads or torch.get_num_threads()} threads)"
    except ImportError:
        torch_version = ""
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}{torch_version}"


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=os.path.dirname(RESULTS)
        )
        return out.stdout.strip() or "uncommitted"
    except OSError:
        return "unknown"


def add_note_option(parser) -> None:
    """A bench's repeatable ``--note TEXT`` (see :func:`write_section`)."""
    parser.add_argument(
        "--note",
        action="append",
        default=[],
        help="a line about how the run went (load on the box, resumes); repeatable",
    )


def write_section(name: str, body: str, notes: list[str] = (), threads: int | None = None) -> None:
    """Replace (or append) the section ``name`` of RESULTS.md with ``body``, stamped with command, date, machine.

    ``notes``: lines about how the run went (from a bench's ``--note``), appended as "Note: ...".
    ``threads``: the torch threads the measurements ran with, for the machine line (see :func:`machine`).
    """
    if notes:
        body = body + "\n\n" + "\n".join(f"Note: {note}" for note in notes)
    stamp = (
        f"- command: `{' '.join(['python', *sys.argv])}`\n"
        f"- date: {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, commit {git_commit()}\n"
        f"- machine: {machine(threads)}\n\n"
    )
    section = f"<!-- bench:{name} -->\n## {name}\n\n{stamp}{body.strip()}\n<!-- /bench:{name} -->\n"
    text = open(RESULTS).read() if os.path.exists(RESULTS) else HEADER
    pattern = re.compile(rf"<!-- bench:{re.escape(name)} -->.*?<!-- /bench:{re.escape(name)} -->\n", re.S)
    text = pattern.sub(lambda _: section, text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + section
    with open(RESULTS, "w") as handle:
        handle.write(text)


def run_child(script: str, args: list, what: str, progress: str | None = None, python: str | None = None):
    """Run ``python script *args`` in a fresh process; return the JSON value on its last stdout line.

    The benchmarks measure each run in its own process (several RLlib algorithms in one
    process slow each other down). ``what`` names the run in the error if it fails. Lines
    of the child's stderr that start with ``progress`` are echoed as they come (long runs
    show where they are); the rest of its stderr is kept for the error message. ``python``: another
    interpreter than this one (e.g. a bench-only virtualenv's).
    """
    import json
    import threading

    proc = subprocess.Popen(
        [python or sys.executable, os.path.abspath(script), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    tail: list[str] = []

    def drain_stderr():
        for line in proc.stderr:
            if progress is not None and line.startswith(progress):
                print(line, end="", file=sys.stderr, flush=True)
            tail.append(line)
            del tail[:-200]

    reader = threading.Thread(target=drain_stderr, daemon=True)
    reader.start()
    stdout = proc.stdout.read()
    proc.wait()
    reader.join()
    lines = [line for line in stdout.splitlines() if line.startswith(("{", "["))]
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"{what} failed (exit {proc.returncode}):\n{''.join(tail)[-4000:]}")
    return json.loads(lines[-1])


def newest_checkpoint(trial_dir: str):
    """A trial directory's newest ``checkpoint_*`` (Tune numbers them in order), or None."""
    found = sorted(glob.glob(os.path.join(trial_dir, "checkpoint_*")))
    return found[-1] if found else None


def checkpoint_config_state(checkpoint: str) -> dict:
    """The algorithm config's state a checkpoint was built with (its ``class_and_ctor_args.pkl``)."""
    import pickle

    with open(os.path.join(checkpoint, "class_and_ctor_args.pkl"), "rb") as handle:
        return pickle.load(handle)["ctor_args_and_kwargs"][0][0]


def write_table(
    out: str, table: str, section: str, body: str, plot=None, readme: str | None = None, readme_table: str | None = None
) -> None:
    """Write a results table everywhere it goes: ``out``/table.md, ``plot(path)`` to ``out``/learning_curves.png,
    the RESULTS.md section ``section`` (``body``), and with ``readme`` the docs' block of that name
    (``readme_table``, default ``table``; see :func:`write_readme_block`)."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "table.md"), "w") as handle:
        handle.write(table + "\n")
    if plot is not None:
        plot(os.path.join(out, "learning_curves.png"))
    write_section(
        section, _doc_blocks().relink(body, os.path.join(os.path.dirname(RESULTS), "table"), os.path.dirname(RESULTS))
    )
    print("written to bench/RESULTS.md and", out)
    if readme:
        write_readme_block(readme, table if readme_table is None else readme_table)


def _doc_blocks():
    """ci/doc_blocks.py (the docs' generated blocks and their links), imported from the repository's ci/."""
    ci = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "ci")
    if ci not in sys.path:
        sys.path.insert(0, ci)
    import doc_blocks

    return doc_blocks


def write_readme_block(name: str, table: str) -> None:
    """Put ``table`` (written for bench/<dir>/, links ``../x``) between ``<!-- name -->`` and ``<!-- /name -->``
    in every
    page holding that block (README.md, docs/*.md), with its links made relative to each page."""
    root = os.path.dirname(os.path.dirname(RESULTS))
    for page in _doc_blocks().write(name, table.splitlines(), root=root, links_from="bench/table"):
        print("written to", os.path.relpath(page, root))
