"""The Tune callback that writes every trial's ``episodes.csv`` as its results arrive (driver side).

It runs before Tune's loggers and takes the records out of the result (so ``progress.csv``
keeps one value per column); the file is written into the trial's directory on the driver,
where Tune's ``result.json`` goes too, so it works whether the trial ran here or on another
node. See :mod:`rllib_moeguide.tune.episodes` for the columns.
"""

from __future__ import annotations

from ray.tune import Callback

from rllib_moeguide.rllib.guided import EPISODES, MOE_GUIDE
from rllib_moeguide.tune.episodes import append_episodes

__all__ = ["EpisodeRecorder"]


class EpisodeRecorder(Callback):
    def on_trial_result(self, iteration, trials, trial, result, **info):
        records = (result.get(MOE_GUIDE) or {}).pop(EPISODES, None)
        if records is None or trial.local_path is None:
            return
        append_episodes(trial.local_path, result["training_iteration"], result.get("time_total_s", 0.0), records)
