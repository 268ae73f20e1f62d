"""Every finished episode of a trial: the ``episodes.csv`` beside Tune's ``result.json`` (no Ray needed).

A guided algorithm returns, with every training result, a record of each episode that
finished in the iteration (``result["moe_guide"]["episodes"]``, see
:class:`~rllib_moeguide.rllib.replay.guidance.GuidanceMixin`); the sweep CLI appends them
to ``<trial dir>/episodes.csv`` as results arrive (:mod:`.recorder`), so the file survives
a crash and grows on with ``--resume``. Columns:

* ``training_iteration``, ``time_total_s`` -- the result that brought the episode (together
  they tell a resumed run's repeated iteration from the first one);
* ``env_steps`` -- lifetime env steps when it ended;
* ``return`` -- extrinsic return (the env's own rewards, never the intrinsic bonus);
* ``length`` -- env steps in the episode;
* ``intrinsic_return`` -- sum of R_sim (or of RND/ICM's reward at entry); empty without either;
* ``checkpoints`` -- checkpoints reached (sparse envs; empty elsewhere);
* ``x_progress`` -- where the body ended up: x at the episode's end minus x at its start
  (sparse envs; empty elsewhere; files written before 2026-12-18 have no such column).

A file is appended to in its own header's columns, so a trial begun by an older version
grows on in the columns it started with.

A trial resumed from a checkpoint repeats the iterations after it: :func:`read_episodes`
keeps, for every iteration, the rows of its last occurrence (the run that continued).
"""

from __future__ import annotations

import csv
import json
import math
import numbers
import os
import warnings
from collections.abc import Iterable
from typing import Any

__all__ = ["EPISODES_FILE", "COLUMNS", "append_episodes", "read_episodes", "records_from_results"]

EPISODES_FILE = "episodes.csv"
COLUMNS = (
    "training_iteration",
    "time_total_s",
    "env_steps",
    "return",
    "length",
    "intrinsic_return",
    "checkpoints",
    "x_progress",
)


def _cell(value: Any) -> str:
    """A CSV cell: empty for None/NaN, floats (numpy's too: their repr is ``np.float64(...)``) round-trip exactly."""
    if value is None:
        return ""
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral):
        value = float(value)
        return "" if math.isnan(value) else repr(value)
    return str(int(value)) if isinstance(value, numbers.Integral) and not isinstance(value, bool) else str(value)


def append_episodes(trial_dir: str, iteration: int, time_total_s: float, records: Iterable[dict]) -> int:
    """Append one result's episode records to ``trial_dir/episodes.csv`` (header on creation); returns the rows
    written."""
    records = list(records)
    path = os.path.join(trial_dir, EPISODES_FILE)
    new = not os.path.isfile(path) or os.path.getsize(path) == 0
    os.makedirs(trial_dir, exist_ok=True)
    cut = not new and _ends_without_newline(path)  # a crash mid-row: start on a fresh line
    columns = COLUMNS if new else _header(path) or COLUMNS  # an older file keeps its own columns
    text = (",".join(columns) + "\n") if new else ("\n" if cut else "")
    for record in records:
        row = {**record, "training_iteration": iteration, "time_total_s": float(time_total_s)}
        text += ",".join(_cell(row.get(column)) for column in columns) + "\n"
    size = os.path.getsize(path) if not new else 0
    try:
        with open(path, "a", newline="") as handle:
            handle.write(text)
            handle.flush()
    except OSError:
        # A full disk mid-write: cut the file back to its last whole row, so no partial row stays (the iterations
        # after the newest checkpoint are rerun on --resume and their records written again).
        with open(path, "r+b") as handle:
            handle.truncate(size)
        raise
    return len(records)


def _header(path: str) -> tuple | None:
    with open(path, newline="") as handle:
        header = next(csv.reader(handle), None)
    return tuple(header) if header else None


def _ends_without_newline(path: str) -> bool:
    with open(path, "rb") as handle:
        handle.seek(-1, os.SEEK_END)
        return handle.read(1) != b"\n"


def _number(text: str) -> float | None:
    return None if text in ("", None) else float(text)


def _latest_run(rows: list[dict]) -> list[dict]:
    """Rows of each iteration's last occurrence: a result whose iteration is not past the previous one's starts
    a resumed run."""
    kept: list[dict] = []
    block, last_iteration = None, None
    for row in rows:
        if row["_block"] != block:
            if last_iteration is not None and row["training_iteration"] <= last_iteration:
                kept = [r for r in kept if r["training_iteration"] < row["training_iteration"]]
            block = row["_block"]
        last_iteration = row["training_iteration"]
        kept.append(row)
    return kept


def read_episodes(trial_dir: str) -> list[dict] | None:
    """The trial's episode records (numbers as floats, missing as None), or None if it has no ``episodes.csv``.

    A line cut by a crash is skipped; a complete row with a value that is not a number is skipped too,
    with a warning naming the file (it is not a crash's doing). See the module docstring for resumed trials.
    """
    path = os.path.join(trial_dir, EPISODES_FILE)
    if not os.path.isfile(path):
        return None
    rows, unreadable = [], []
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            return []
        for cells in reader:
            if len(cells) != len(header):
                continue
            try:
                row = {name: _number(cell) for name, cell in zip(header, cells)}
            except ValueError:
                unreadable.append((reader.line_num, cells))
                continue
            if row.get("training_iteration") is None:
                continue
            row["_block"] = (row["training_iteration"], row.get("time_total_s"))  # one result's rows
            rows.append(row)
        last_line = reader.line_num
    unreadable = [(line, cells) for line, cells in unreadable if line != last_line]  # the last one may be a crash's cut
    if unreadable:
        warnings.warn(
            f"{path}: skipped {len(unreadable)} row(s) with values that are not numbers (first, line "
            f"{unreadable[0][0]}: {','.join(unreadable[0][1])})",
            stacklevel=2,
        )
    return [{k: v for k, v in row.items() if k != "_block"} for row in _latest_run(rows)]


def records_from_results(result_lines: Iterable[str]) -> list[dict] | None:
    """Episode records carried in Tune ``result.json`` lines (runs without the recorder), latest run kept.

    None if no result carries records (a run of an older version: only RLlib's per-iteration means).
    """
    rows, carried = [], False
    for block, line in enumerate(result_lines):
        try:
            result = json.loads(line)
        except json.JSONDecodeError:
            continue
        records = (result.get("moe_guide") or {}).get("episodes")
        if not isinstance(records, list):
            continue
        carried = True
        for record in records:
            rows.append(
                {
                    **{c: record.get(c) for c in COLUMNS},
                    "training_iteration": result.get("training_iteration"),
                    "time_total_s": result.get("time_total_s"),
                    "_block": block,
                }
            )
    if not carried:
        return None
    return [{k: v for k, v in row.items() if k != "_block"} for row in _latest_run(rows)]
