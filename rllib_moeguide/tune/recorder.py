"""The Tune callback that writes every trial's ``episodes.csv`` as its results arrive (driver side).

It runs before Tune's loggers and takes the records out of the result (so ``progress.csv``
keeps one value per column); the file is written into the trial's directory on the driver,
where Tune's ``result.json`` goes too, so it works whether the trial ran here or on another
node. See :mod:`rllib_moeguide.tune.episodes` for the columns.

Resumed trials: Tune writes a trial's files into a *staging* directory of the current Ray
session (``trial.local_path``) and syncs that directory up to the output
(``trial.path``), file over file. A resumed sweep starts a new session, hence an empty
staging directory, and a file begun there from the resumed iteration on would replace the
output's whole ``episodes.csv`` at the next sync -- every episode before the checkpoint
lost (this happened to the runs of 2026-12-18 before this callback restored the file). So,
like Tune's own ``result.json`` / ``progress.csv`` loggers (``_restore_from_remote``), a
trial restored from a checkpoint first gets the output's ``episodes.csv`` copied into its
staging directory, and the records go on from there; :func:`~rllib_moeguide.tune.episodes.read_episodes`
keeps the continuing run of the iterations repeated after the checkpoint.
"""

from __future__ import annotations

import os
from pathlib import Path

from ray.tune import Callback

from rllib_moeguide.rllib.guided import EPISODES, MOE_GUIDE
from rllib_moeguide.tune.episodes import EPISODES_FILE, append_episodes
from rllib_moeguide.tune.guard import disk_full_line, is_disk_full, stop_sweep

__all__ = ["EpisodeRecorder", "restore_episodes_file"]


def restore_episodes_file(trial) -> bool:
    """Copy the output's ``episodes.csv`` of a trial restored from a checkpoint into its staging directory.

    Does nothing (returns False) for a trial without a checkpoint (it starts from scratch), when
    the staging directory has the file already, or when the output has none. Read through the
    trial's storage filesystem, as Tune's loggers restore theirs (so cloud storage works too).
    """
    if trial.checkpoint is None or trial.local_path is None:
        return False
    local = os.path.join(trial.local_path, EPISODES_FILE)
    if os.path.isfile(local):
        return False
    import pyarrow.fs

    storage = trial.storage
    remote = Path(storage.trial_fs_path, EPISODES_FILE).as_posix()
    if storage.storage_filesystem.get_file_info(remote).type != pyarrow.fs.FileType.File:
        return False
    os.makedirs(trial.local_path, exist_ok=True)
    pyarrow.fs.copy_files(remote, local, source_filesystem=storage.storage_filesystem)
    return True


class EpisodeRecorder(Callback):
    def on_trial_start(self, iteration, trials, trial, **info):
        # Where Tune's loggers restore result.json (LoggerCallback.on_trial_start), before the trial's first result.
        restore_episodes_file(trial)

    def on_trial_result(self, iteration, trials, trial, result, **info):
        records = (result.get(MOE_GUIDE) or {}).pop(EPISODES, None)
        if records is None or trial.local_path is None:
            return
        try:
            append_episodes(trial.local_path, result["training_iteration"], result.get("time_total_s", 0.0), records)
        except OSError as err:
            if not is_disk_full(err):
                raise
            stop_sweep(
                disk_full_line(trial.local_path, f"trial {trial.trial_id}'s episode records could not be written")
            )
