"""Write one benchmark's section into its experiment's page (bench/<experiment>/README.md), keeping the rest, and
rebuild the index of every page (bench/RESULTS.md).

A page holds what was written by hand about an experiment (pre-registrations, readings) and the sections the bench
scripts generate, each between ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` and stamped with its command,
date, commit and machine. A script that writes section ``NAME`` rewrites only that block; a new section goes to the
page :func:`section_page` names.
"""

from __future__ import annotations

import glob
import os
import platform
import re
import shlex
import subprocess
import sys
from datetime import datetime, timezone

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "RESULTS.md")

#: Each experiment page's title (its directory under bench/); a page not listed is titled by its directory.
PAGE_TITLES = {
    "speed": "Speed: throughput, overhead and learning parity of the SAC paths",
    "experts": "Shipped SAC experts",
    "quickstart_run": "The quick start (`make run`) and the candidates that chose its task",
    "novelty": "Region-specific decay, measured without RL",
    "repro_swimmer": "Swimmer-v5 reproductions at reduced budgets (`repro_swimmer`)",
    "repro_swimmer_fresh_seeds": "Swimmer-v5: the best arm on fresh seeds",
    "repro_maze": "The large point maze, a confirmatory run (`repro_maze`)",
    "reduced": "The paper's table at a tenth of its budget (the reduced table)",
    "sparse_reduced": "Sparse locomotion at a tenth of the budget (the sparse reduced table)",
    "sparse_ant_300k": "SparseAnt-v5, the longer run (300k env steps)",
    "ablations": "Ablations: incomplete and imperfect demonstrations, decay, thresholds, RND/ICM",
    "ppo": "PPO with and without MoE-GUIDE",
    "test_suite": "The test suite's wall time",
    "gemm": "Which library multiplies the learner's matrices: torch's BLAS (MKL) or oneDNN",
}


def page_title(page: str) -> str:
    """A page's title: :data:`PAGE_TITLES`, else the run directory's name."""
    return PAGE_TITLES.get(page, f"Run `{page}`")


PAGE_INTRO = (
    "Index of every experiment: [bench/RESULTS.md](../RESULTS.md). Sections between `<!-- bench:... -->` markers are "
    "written by the script their command names (rerunning it rewrites them); the rest was written by hand: "
    "pre-registrations, readings."
)
INDEX_HEADER = (
    "# Benchmark results\n\n"
    "One page per experiment, each with its figures and CSVs beside it: what was pre-registered, what ran (command, "
    "date, commit, machine with every generated section) and what it showed. The pages' generated sections are "
    "rewritten by the bench scripts (`bench/results.py`); this index is rebuilt with them.\n"
)
#: Generated sections without a run directory of their own, by name (prefix) -> page.
_SECTION_PAGES = (
    ("reduced table", "reduced"),
    ("sparse reduced table", "sparse_reduced"),
    ("SparseAnt 300k", "sparse_ant_300k"),
    ("ablations", "ablations"),
    ("PPO", "ppo"),
    ("quickstart candidates", "quickstart_run"),
    ("novelty", "novelty"),
    ("guidance (sparse_reduced before a run", "sparse_reduced"),
    ("guidance (ablations before a run", "ablations"),
    ("guidance (motion_bands before a run", "ablations"),
    ("guidance (motion_bands_heldpose before a run", "ablations"),
    ("similarity", "speed"),
    ("overhead", "speed"),
    ("throughput", "speed"),
    ("parity", "speed"),
    ("JAX update prototype", "speed"),
    ("trial threads", "speed"),
    ("GEMM libraries", "gemm"),
    ("update divergence", "gemm"),
    ("update step profile", "update_step_variants"),
)


def machine(threads: int | None = None) -> str:
    """One line describing this machine: CPU model, cores, Python, torch.

    ``threads``: the torch intra-op threads the measured processes ran with, when a bench set them
    (default: this process's count, i.e. torch's own).
    """
    cpu = platform.processor() or "unknown CPU"
    flags: set[str] = set()
    family = model = None  # x86 family/model: tells CPU generations apart where the model name does not
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name") and cpu == (platform.processor() or "unknown CPU"):
                    cpu = line.split(":", 1)[1].strip()
                elif line.startswith("cpu family") and family is None:
                    family = line.split(":", 1)[1].strip()
                elif line.split(":", 1)[0].strip() == "model" and model is None:
                    model = line.split(":", 1)[1].strip()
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
    if family is not None and model is not None:
        cpu += f", family {family} model {model}" + (" (Zen 5)" if "AMD" in cpu and family == "26" else "")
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


def section_page(name: str) -> str:
    """The experiment page (a directory under bench/) a new section ``name`` goes to.

    ``reproduction (X)`` and ``behaviour (X)`` go to run X's directory, ``guidance (SWEEP: ENV)`` to that env's run
    (``reduced_hopper``, ``sparse_reduced_ant``, ...), the others as :data:`_SECTION_PAGES` says; anything else to a
    directory named after the section.
    """
    run = re.fullmatch(r"(?:reproduction|behaviour) \((\w+)\)", name)
    if run:
        return run.group(1)
    guided = re.fullmatch(r"guidance \((\w+): (?:rllib_moeguide/)?(?:Sparse)?(\w+?)-v\d+\)", name)
    if guided:
        return f"{guided.group(1)}_{guided.group(2).lower()}"
    for prefix, page in _SECTION_PAGES:
        if name.startswith(prefix):
            return page
    return re.sub(r"[^\w]+", "_", name).strip("_").lower()


def pages(bench_dir: str | None = None) -> list[str]:
    """Every experiment page (bench/*/README.md), sorted."""
    return sorted(glob.glob(os.path.join(bench_dir or os.path.dirname(RESULTS), "*", "README.md")))


def _page_holding(name: str, bench_dir: str) -> str | None:
    for path in pages(bench_dir):
        with open(path) as handle:
            if f"<!-- bench:{name} -->" in handle.read():
                return path
    return None


def write_section(name: str, body: str, notes: list[str] = (), threads: int | None = None) -> str:
    """Replace (or append) section ``name`` of its experiment's page with ``body``, stamped with command, date,
    machine; rebuild the index. Returns the page's path.

    ``body``'s relative links are written for bench/ (``reduced_hopper/x.csv``); they are made relative to the page.
    ``notes``: lines about how the run went (from a bench's ``--note``), appended as "Note: ...".
    ``threads``: the torch threads the measurements ran with, for the machine line (see :func:`machine`).
    """
    bench_dir = os.path.dirname(RESULTS)
    path = _page_holding(name, bench_dir) or os.path.join(bench_dir, section_page(name), "README.md")
    if notes:
        body = body + "\n\n" + "\n".join(f"Note: {note}" for note in notes)
    body = _doc_blocks().relink(body, bench_dir, os.path.dirname(path))
    stamp = (
        f"- command: `{shlex.join(['python', *sys.argv])}`\n"
        f"- date: {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}, commit {git_commit()}\n"
        f"- machine: {machine(threads)}\n\n"
    )
    section = f"<!-- bench:{name} -->\n## {name}\n\n{stamp}{body.strip()}\n<!-- /bench:{name} -->\n"
    page = os.path.basename(os.path.dirname(path))
    if os.path.exists(path):
        text = open(path).read()
    else:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        text = f"# {page_title(page)}\n\n{PAGE_INTRO}\n"
    pattern = re.compile(rf"<!-- bench:{re.escape(name)} -->.*?<!-- /bench:{re.escape(name)} -->\n", re.S)
    text = pattern.sub(lambda _: section, text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + section
    with open(path, "w") as handle:
        handle.write(text)
    write_index()
    print("written to", os.path.relpath(path, os.path.dirname(bench_dir)), "(index: bench/RESULTS.md)")
    return path


def write_index() -> None:
    """bench/RESULTS.md: every experiment page with its title, its generated sections and when each was written."""
    bench_dir = os.path.dirname(RESULTS)
    lines = [INDEX_HEADER, "| experiment | generated sections (last written) |", "|---|---|"]
    for path in pages(bench_dir):
        text = open(path).read()
        page = os.path.basename(os.path.dirname(path))
        title = text.split("\n", 1)[0].lstrip("# ").strip() if text.startswith("# ") else page
        sections = []
        for match in re.finditer(
            r"^<!-- bench:([^\n]+?) -->\n## [^\n]*\n\n(?:- command: [^\n]*\n)?- date: (\d{4}-\d\d-\d\d)", text, re.M
        ):
            sections.append(f"{match.group(1)} ({match.group(2)})")
        lines.append(f"| [{title}]({page}/README.md) | {'; '.join(sections) or '–'} |")
    with open(RESULTS, "w") as handle:
        handle.write("\n".join(lines) + "\n")


def run_child(
    script: str, args: list, what: str, progress: str | None = None, python: str | None = None, env: dict | None = None
):
    """Run ``python script *args`` in a fresh process; return the JSON value on its last stdout line.

    The benchmarks measure each run in its own process (several RLlib algorithms in one
    process slow each other down). ``what`` names the run in the error if it fails. Lines
    of the child's stderr that start with ``progress`` are echoed as they come (long runs
    show where they are); the rest of its stderr is kept for the error message. ``python``: another
    interpreter than this one (e.g. a bench-only virtualenv's). ``env``: variables added to this process's
    environment for the child.
    """
    import json
    import threading

    proc = subprocess.Popen(
        [python or sys.executable, os.path.abspath(script), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **env} if env else None,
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
    """A trial directory's newest ``checkpoint_*`` that reads back (a damaged newer one is skipped with a warning:
    ``rllib_moeguide.rllib.damaged.newest_usable_checkpoint``), or None."""
    from rllib_moeguide.rllib.damaged import newest_usable_checkpoint

    return newest_usable_checkpoint(trial_dir)


def checkpoint_config_state(checkpoint: str) -> dict:
    """The algorithm config's state a checkpoint was built with (its ``class_and_ctor_args.pkl``)."""
    import pickle

    with open(os.path.join(checkpoint, "class_and_ctor_args.pkl"), "rb") as handle:
        return pickle.load(handle)["ctor_args_and_kwargs"][0][0]


def write_table(
    out: str, table: str, section: str, body: str, plot=None, readme: str | None = None, readme_table: str | None = None
) -> None:
    """Write a results table everywhere it goes: ``out``/table.md, ``plot(path)`` to ``out``/learning_curves.png,
    the section ``section`` of its experiment page (``body``), and with ``readme`` the docs' block of that name
    (``readme_table``, default ``table``; see :func:`write_readme_block`)."""
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "table.md"), "w") as handle:
        handle.write(table + "\n")
    if plot is not None:
        plot(os.path.join(out, "learning_curves.png"))
    write_section(
        section, _doc_blocks().relink(body, os.path.join(os.path.dirname(RESULTS), "table"), os.path.dirname(RESULTS))
    )
    print("written to", out)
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
