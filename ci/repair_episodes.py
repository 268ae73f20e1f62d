"""Put back the episode records a resumed sweep lost before 2026-12-18 (the recorder bug fixed that day).

    python ci/repair_episodes.py SWEEP_DIR STAGING_DIR [--dry-run]

Before commit dc22a29 a sweep resumed with ``--resume`` began each trial's ``episodes.csv``
afresh in the new Ray session's staging directory, and Tune's sync replaced the output's
whole file with it: the records of the iterations before the restored checkpoint were lost
from ``SWEEP_DIR/<trial>/episodes.csv``. The first leg's file often still lies in that leg's
staging directory, ``/tmp/ray/session_<date>_<id>/artifacts/<start>/<name>/driver_artifacts``
(STAGING_DIR). For every trial of SWEEP_DIR whose records begin after iteration 1, this
writes the staging file's rows of the iterations before the output's first one, followed by
the output's own rows (the resumed run's), and says per trial what it did. A trial whose
output file already begins at iteration 1, or whose staging file is missing or does not
reach back further, is left alone. Never run it while the sweep runs (Tune syncs the
staging directory over the output).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys


def _rows(path: str) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, [])
        return header, [row for row in reader if len(row) == len(header)]


def repair(trial_out: str, trial_staging: str, dry_run: bool = False) -> str:
    """Repair one trial's episodes.csv; returns what was done, in a line."""
    out, staged = os.path.join(trial_out, "episodes.csv"), os.path.join(trial_staging, "episodes.csv")
    if not os.path.isfile(out):
        return "no episodes.csv in the output: left alone"
    header, rows = _rows(out)
    if not rows:
        return "no records in the output: left alone"
    first = int(float(rows[0][0]))
    if first <= 1:
        return "begins at iteration 1: nothing lost"
    if not os.path.isfile(staged):
        return f"begins at iteration {first}; no staging file at {staged}: left alone"
    staged_header, staged_rows = _rows(staged)
    if staged_header != header:
        return f"begins at iteration {first}; the staging file has other columns ({staged_header}): left alone"
    earlier = [row for row in staged_rows if int(float(row[0])) < first]
    if not earlier:
        return f"begins at iteration {first}; the staging file has nothing before it: left alone"
    if not dry_run:
        tmp = out + ".repair"
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(earlier + rows)
        os.replace(tmp, out)
    iterations = sorted({int(float(row[0])) for row in earlier})
    return (
        f"{'would put' if dry_run else 'put'} back {len(earlier)} record(s) of iterations "
        f"{iterations[0]}-{iterations[-1]} "
        f"before the output's {len(rows)} (from iteration {first})"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", help="the sweep's output directory (OUTPUT/NAME)")
    parser.add_argument("staging", help="the first leg's staging directory (.../driver_artifacts)")
    parser.add_argument("--dry-run", action="store_true", help="say what would be done, change nothing")
    args = parser.parse_args(argv)
    for where, path in (("sweep", args.sweep), ("staging", args.staging)):
        if not os.path.isdir(path):
            parser.error(f"{where} directory {path!r} does not exist")
    trials = sorted(d for d in os.listdir(args.sweep) if os.path.isfile(os.path.join(args.sweep, d, "params.json")))
    if not trials:
        parser.error(f"{args.sweep!r} has no trial directories (with params.json)")
    for trial in trials:
        print(f"{trial}: {repair(os.path.join(args.sweep, trial), os.path.join(args.staging, trial), args.dry_run)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
