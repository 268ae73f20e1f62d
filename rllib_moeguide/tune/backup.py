"""A copy of Tune's sweep state that a crash or a full disk cannot damage, and ``--resume`` from it.

Tune keeps a sweep's state (its trials, their configs and newest checkpoints) in ``experiment_state-<time>.json``
and copies it up from the driver's staging directory without a rename, so a write cut short -- a full disk, a
killed driver -- leaves a truncated file, and ``Tuner.restore`` then fails ("Failed to restore the run state").
:class:`StateBackup` (a Tune callback on the driver) keeps ``experiment_state.backup.json``: after every trial
checkpoint, the newest state file is copied there through a temporary file and a rename, only when it reads as
JSON. The backup lags the state by at most the sweep's last checkpoint round, and Tune keeps each trial's two newest
checkpoints, so the checkpoints it names are still on disk.

:func:`recover_state` is what ``--resume`` does when the newest state file is damaged: it moves the damaged file
aside (``<name>.damaged``, kept) and puts the backup in its place, and says so in one line; Tune then restores the
sweep from it -- each trial from the checkpoint the backup names, its episode records continuing as after any resume
(the iterations after that checkpoint are rerun and counted once).
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import time

from ray.tune import Callback

__all__ = ["StateBackup", "BACKUP_FILE", "newest_state", "readable", "recover_state"]

#: The backup's name in the experiment directory (not a name Tune's ``experiment_state-*.json`` pattern matches).
BACKUP_FILE = "experiment_state.backup.json"


def newest_state(experiment: str) -> str | None:
    """The state file Tune restores from (the newest ``experiment_state-*.json``), or None."""
    states = sorted(glob.glob(os.path.join(experiment, "experiment_state-*.json")))
    return states[-1] if states else None


def readable(path: str) -> str | None:
    """None when ``path`` reads as JSON, else why not (one phrase)."""
    try:
        with open(path) as handle:
            json.load(handle)
    except (OSError, ValueError) as err:
        return f"{os.path.getsize(path) if os.path.exists(path) else 0:,} bytes, {type(err).__name__}: {err}"
    return None


def _copy_atomically(source: str, target: str) -> None:
    tmp = f"{target}.tmp{os.getpid()}"
    try:
        shutil.copyfile(source, tmp)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


class StateBackup(Callback):
    """Keep ``experiment/experiment_state.backup.json``: the newest readable Tune state, after each trial checkpoint.

    Args:
        experiment: The experiment directory (local).
    """

    def __init__(self, experiment: str) -> None:
        self.experiment = experiment

    def backup(self) -> bool:
        """Copy the newest state file to the backup if it reads; True if it did."""
        state = newest_state(self.experiment)
        if state is None or readable(state) is not None:
            return False
        try:
            _copy_atomically(state, os.path.join(self.experiment, BACKUP_FILE))
        except OSError:  # a full disk: the previous backup stays whole (the guard stops the sweep)
            return False
        return True

    def on_checkpoint(self, iteration, trials, trial, checkpoint, **info):
        self.backup()


def recover_state(experiment: str) -> tuple[bool, str | None]:
    """Before ``--resume``: ``(ok, line)``. The newest state reads: ``(True, None)``. It is damaged and a readable
    backup exists: the damaged file moved aside, the backup put in its place, ``(True, what was done)``. Damaged and
    no usable backup: ``(False, what is damaged and what to do)``."""
    state = newest_state(experiment)
    if state is None or (why := readable(state)) is None:
        return True, None
    backup = os.path.join(experiment, BACKUP_FILE)
    trials = [d for d in glob.glob(os.path.join(experiment, "*")) if os.path.isfile(os.path.join(d, "params.json"))]
    if os.path.isfile(backup) and readable(backup) is None:
        aside = f"{state}.damaged"
        os.replace(state, aside)
        _copy_atomically(backup, state)
        when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(os.path.getmtime(backup)))
        return True, (
            f"--resume: Tune's sweep state {os.path.basename(state)} was damaged ({why}); moved to "
            f"{os.path.basename(aside)} and replaced by its backup of {when} ({BACKUP_FILE}): each trial resumes "
            "from the checkpoint the backup names"
        )
    return False, (
        f"--resume: Tune's sweep state {state} is damaged ({why}) and there is no readable backup ({BACKUP_FILE}, "
        f"written by sweeps started with this version), so Tune cannot restore the sweep; nothing was changed -- the "
        f"{len(trials)} trial directories under {experiment} keep their checkpoints and episode records: start the "
        "plan again in another --output"
    )
