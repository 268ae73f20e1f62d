"""Keep Ray's and RLlib's routine messages out of our commands' output (their ``--verbose`` shows them).

A sweep of four trials used to print RLlib's "You are running SAC on the new API stack!"
30-66 times (every config validation, in the driver and in each trial), Tune's "Install
gputil for GPU system monitoring." and "Checkpoint successfully created at: ..." per trial
and checkpoint, and RLlib-internal deprecation notices that a user cannot act on. Our own
progress lines, Tune's status table, warnings about the user's setup and every error stay.

MuJoCo prints its own warnings and appends them to a MUJOCO_LOG.TXT in the working directory:
each HalfCheetah-v5 built said that Gymnasium's model file uses a deprecated attribute.
:func:`quiet_mujoco` sends MuJoCo's warnings through Python's logging instead, without that one.

:func:`quiet_libraries` filters those records at the loggers that emit them (so it works
before or after Ray configures its handlers) and sets :data:`QUIET_ENV`, which the Tune
trainable reads in each trial process (:mod:`rllib_moeguide.tune.trial`). Nothing here
imports Ray.
"""

from __future__ import annotations

import logging
import os
import warnings

from rllib_moeguide.log import quiet_mujoco

__all__ = ["quiet_libraries", "quiet_mujoco", "QUIET_ENV", "quiet_requested"]

#: Set to "1" by :func:`quiet_libraries`; trial processes (which inherit it) quiet themselves.
QUIET_ENV = "RLLIB_MOEGUIDE_QUIET"

# (logger, text of the routine messages it emits; None: every record below ERROR).
_ROUTINE = {
    "ray.rllib.algorithms.algorithm_config": ("on the new API stack!",),
    "ray.rllib.algorithms.sac.sac": ("on the new API stack!",),
    "ray.rllib.algorithms.dqn.dqn": ("on the new API stack!",),
    "ray.tune.utils.util": ("Install gputil",),
    "ray.train._internal.storage": ("Checkpoint successfully created",),
    "ray._common.deprecation": None,  # RLlib-internal API deprecations (not the user's code)
}


class _DropRoutine(logging.Filter):
    def __init__(self, texts) -> None:
        super().__init__()
        self.texts = texts

    def filter(self, record: logging.LogRecord) -> bool:
        if self.texts is None:
            return record.levelno >= logging.ERROR
        message = record.getMessage()
        return not any(text in message for text in self.texts)


def quiet_requested() -> bool:
    """Whether a parent process asked for quiet output (:data:`QUIET_ENV`)."""
    return os.environ.get(QUIET_ENV) == "1"


def quiet_libraries() -> None:
    """Drop the routine messages of Ray, Tune, RLlib and MuJoCo in this process and in the processes it starts
    (idempotent)."""
    os.environ[QUIET_ENV] = "1"
    quiet_mujoco()
    for name, texts in _ROUTINE.items():
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropRoutine) for f in logger.filters):
            logger.addFilter(_DropRoutine(texts))
    # Deprecation notices of libraries (gymnasium, ray.data, setuptools) are for their developers.
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    os.environ["PYTHONWARNINGS"] = ",".join(
        filter(None, [os.environ.get("PYTHONWARNINGS"), "ignore::DeprecationWarning"])
    )
