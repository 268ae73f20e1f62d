"""Keep a sweep's records without its checkpoints: ``python -m rllib_moeguide.tune.keep SWEEP_DIR DEST``.

A sweep directory (``OUTPUT/NAME`` of ``python -m rllib_moeguide.tune``) holds, per trial, its
checkpoints -- weights, optimiser state and, as our sweeps save it, the replay buffer: hundreds of MB
for a long trial -- beside the few files :mod:`rllib_moeguide.tune.report` reads. This copies only
those, per trial, into ``DEST/<trial>/``:

* ``params.json`` -- the trial's config, label, setting and seed (whole);
* ``episodes.csv`` -- every finished episode (whole; see :mod:`rllib_moeguide.tune.episodes`);
* ``result.json`` -- one line per iteration with the curve columns only (the keys of
  :data:`rllib_moeguide.tune.report.COLUMNS`; a trial without ``episodes.csv`` keeps the records its
  results carry, too) and Tune's timing (:data:`rllib_moeguide.tune.report.TIMING_KEYS`, so the run time
  stays checkable). Tune's full lines are ~10-20 KB each; these are ~0.4 KB.

``DEST`` is then itself a sweep directory the report and ``bench/reproduction.py`` read, with the same tables
(checkpoint-dependent extras such as the point mazes' ``trajectories.png`` aside). Trials of several runs kept into
one ``DEST`` -- e.g. a long sweep run one trial per session with ``--seeds`` and ``--only`` -- are reported
together::

    python -m rllib_moeguide.tune --config tune_configs/sparse_reduced.yaml --env rllib_moeguide/SparseAnt-v5 \\
        --only MoE-GUIDE --seeds 0 --budget 3 --output results/ant-moe-s0
    python -m rllib_moeguide.tune.keep results/ant-moe-s0/sparse_reduced bench/sparse_ant_300k/trials --planned 300000

A trial already in ``DEST`` is refused (nothing is written) unless ``--replace``; with ``--planned
STEPS`` a trial that stopped short of ``STEPS`` env steps is refused unless ``--partial`` (a partial
trial kept by mistake would enter the final tables as if it had finished).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from rllib_moeguide.tune.episodes import EPISODES_FILE
from rllib_moeguide.tune.summary import format_duration
from rllib_moeguide.tune.trial_files import (
    COLUMNS,
    PARAMS_FILE,
    RESULT_FILE,
    TIMING_KEYS,
    env_steps_reached,
    result_lines,
    result_value,
    training_seconds,
    trial_dirs,
    trial_meta,
)

__all__ = ["KeepError", "KeptTrial", "keep_records"]

#: The result keys a trial without episodes.csv also keeps: its episode records (see episodes.records_from_results).
_RECORDS_KEY = "moe_guide/episodes"


class KeepError(ValueError):
    """A trial cannot be kept as asked (already kept, or short of the planned env steps); nothing was written."""


@dataclass(frozen=True)
class KeptTrial:
    trial: str  #: the trial directory's name (also its name under DEST)
    env_steps: float | None  #: lifetime env steps at its last result
    iterations: int  #: result lines kept
    seconds: float | None  #: in its training iterations (report.training_seconds); None if its results carry no timing
    bytes_kept: int
    bytes_left_out: int  #: checkpoints and the rest of Tune's files


def _slim(result: dict, keys: Sequence[str]) -> dict:
    """``result`` with only ``keys`` (``a/b`` paths), nested as Tune wrote them."""
    slim: dict = {}
    for key in keys:
        value = result_value(result, key)
        if value is None:
            continue
        node = slim
        parts = key.split("/")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return slim


def _dir_bytes(path: str) -> int:
    return sum(os.path.getsize(os.path.join(root, name)) for root, _, names in os.walk(path) for name in names)


def keep_records(
    sweep_dir: str,
    dest: str,
    *,
    planned: int | None = None,
    partial: bool = False,
    replace: bool = False,
    envs: Sequence[str] | None = None,
) -> list[KeptTrial]:
    """Copy every sweep trial's records (not its checkpoints) from ``sweep_dir`` into ``dest/<trial>/``.

    ``envs``: only the trials on these envs (e.g. one env's finished trials of a sweep whose other env still runs,
    each env into its own ``dest``); the others are neither checked nor copied.
    Every trial is checked before anything is written, so a refusal leaves ``dest`` as it was.

    Raises:
        FileNotFoundError: ``sweep_dir`` does not exist or holds no sweep trial.
        KeepError: a trial is already in ``dest`` (without ``replace``), or stopped short of
            ``planned`` env steps (without ``partial``), or no trial is on ``envs``.
    """
    metas = {t: meta for t in trial_dirs(sweep_dir) if (meta := trial_meta(t)) is not None}
    trials = list(metas)
    if not trials:
        raise FileNotFoundError(
            f"{sweep_dir}: no sweep trial here (a trial directory has a params.json written by "
            f"python -m rllib_moeguide.tune); give OUTPUT/NAME, e.g. results/run/sparse_reduced"
        )
    if envs is not None:
        trials = [t for t in trials if metas[t]["env"] in envs]
        if not trials:
            raise KeepError(
                f"{sweep_dir}: no trial on env {', '.join(map(repr, envs))}; its trials are on "
                f"{', '.join(sorted(map(repr, {meta['env'] for meta in metas.values()})))}"
            )
    plans = []
    for trial_dir in trials:
        name = os.path.basename(trial_dir)
        has_episodes = os.path.isfile(os.path.join(trial_dir, EPISODES_FILE))
        keys = list(COLUMNS) + list(TIMING_KEYS) + ([] if has_episodes else [_RECORDS_KEY])
        # Lines as written, not read_results' one per iteration: a resumed trial's repeated iterations are kept,
        # and the report picks the last of each, as it does on the original.
        slim = [_slim(result, keys) for result in result_lines(os.path.join(trial_dir, RESULT_FILE))]
        steps = env_steps_reached(slim)
        if planned is not None and not partial and (steps is None or steps < planned):
            raise KeepError(
                f"{trial_dir}: reached {0 if steps is None else int(steps):,} of the planned {planned:,} env steps; "
                f"finish it (python -m rllib_moeguide.tune ... --resume) or keep it anyway with --partial"
            )
        target = os.path.join(dest, name)
        if os.path.exists(target) and not replace:
            raise KeepError(f"{target} exists (kept before); --replace overwrites it")
        plans.append((trial_dir, target, steps, has_episodes, slim))
    kept = []
    for trial_dir, target, steps, has_episodes, slim in plans:
        if os.path.exists(target):
            shutil.rmtree(target)
        os.makedirs(target)
        shutil.copy2(os.path.join(trial_dir, PARAMS_FILE), target)
        if has_episodes:
            shutil.copy2(os.path.join(trial_dir, EPISODES_FILE), target)
        if os.path.isfile(os.path.join(trial_dir, RESULT_FILE)):
            with open(os.path.join(target, RESULT_FILE), "w") as out:
                out.writelines(json.dumps(result) + "\n" for result in slim)
        kept_bytes = _dir_bytes(target)
        kept.append(
            KeptTrial(
                os.path.basename(target),
                steps,
                len(slim),
                training_seconds(slim),
                kept_bytes,
                max(_dir_bytes(trial_dir) - kept_bytes, 0),
            )
        )
    return kept


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tune.keep",
        description="Copy a sweep's records (params.json, episodes.csv, the curve columns of "
        "result.json) without its checkpoints, to report or commit them.",
    )
    parser.add_argument("sweep_dir", help="sweep directory (OUTPUT/NAME of python -m rllib_moeguide.tune)")
    parser.add_argument("dest", help="where the trials go (DEST/<trial>/); may already hold trials of other runs")
    parser.add_argument(
        "--planned",
        type=int,
        default=None,
        metavar="STEPS",
        help="refuse trials that stopped short of STEPS env steps (the sweep's stop_env_steps)",
    )
    parser.add_argument("--partial", action="store_true", help="with --planned: keep short trials anyway")
    parser.add_argument("--replace", action="store_true", help="overwrite trials already in DEST")
    parser.add_argument(
        "--env",
        action="append",
        default=None,
        metavar="ID",
        help="keep only the trials on this env (repeat for several); the others are neither checked nor copied -- "
        "e.g. one env's finished trials while the sweep's other env still runs",
    )
    args = parser.parse_args(argv)
    if args.planned is not None and args.planned < 1:
        print(f"error: --planned must be >= 1 env steps, got {args.planned}", file=sys.stderr)
        return 2
    try:
        kept = keep_records(
            args.sweep_dir, args.dest, planned=args.planned, partial=args.partial, replace=args.replace, envs=args.env
        )
    except (FileNotFoundError, KeepError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for trial in kept:
        steps = "no result" if trial.env_steps is None else f"{int(trial.env_steps):,} env steps"
        took = "" if trial.seconds is None else f" in {format_duration(trial.seconds)} of training iterations"
        print(
            f"kept {trial.trial}: {steps}, {trial.iterations} iterations{took}, {trial.bytes_kept / 1e3:,.0f} kB "
            f"({trial.bytes_left_out / 1e6:,.1f} MB of checkpoints and Tune files left out)"
        )
    held = len(trial_dirs(args.dest))
    print(
        f"{len(kept)} trial(s) kept; {args.dest} holds {held} -- report them with "
        f"python -m rllib_moeguide.tune.report {args.dest}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
