"""The package's logger: every library module logs through ``logging.getLogger("rllib_moeguide.<module>")``.

What a run prints about itself -- the resolved recipe, the model's fit, the thresholds found, what they pay -- goes to
the ``rllib_moeguide`` logger at INFO (warnings at WARNING). So that these lines show where they always have (the
console, and each Tune trial's log) without any setup, the package gives that logger one handler of its own: plain
messages on the current ``sys.stdout``, level INFO, not propagated to the root logger. Configure it like any logger::

    import logging
    logging.getLogger("rllib_moeguide").setLevel(logging.WARNING)      # only warnings
    logging.getLogger("rllib_moeguide").handlers.clear()               # and propagate=True: your own handlers

The command-line tools' own output (tables, summaries, "written to ...") stays on stdout through ``print``.

MuJoCo prints its warnings itself and appends them to a MUJOCO_LOG.TXT in the working directory; the tools call
:func:`quiet_mujoco`, which sends them to the ``mujoco`` logger instead (without those about Gymnasium's model files).
"""

from __future__ import annotations

import logging
import sys

__all__ = ["PACKAGE_LOGGER", "get_logger", "quiet_mujoco"]

PACKAGE_LOGGER = "rllib_moeguide"


class _CurrentStdout(logging.StreamHandler):
    """A StreamHandler on whatever ``sys.stdout`` is when a record is emitted (pytest's capture, a redirect, Tune's
    per-trial log file), not the stream it was created with."""

    def __init__(self) -> None:
        super().__init__(sys.stdout)

    @property
    def stream(self):  # type: ignore[override]
        return sys.stdout

    @stream.setter
    def stream(self, value) -> None:  # StreamHandler.__init__ and setStream assign it; the current stdout wins
        pass


def _configure() -> None:
    package = logging.getLogger(PACKAGE_LOGGER)
    if getattr(package, "_rllib_moeguide_configured", False):
        return
    package._rllib_moeguide_configured = True  # once per process, even if the user removed the handler since
    if not package.handlers:
        handler = _CurrentStdout()
        handler.setFormatter(logging.Formatter("%(message)s"))
        package.addHandler(handler)
        package.propagate = False
    if package.level == logging.NOTSET:
        package.setLevel(logging.INFO)


def get_logger(name: str) -> logging.Logger:
    """The logger of module ``name`` (a child of ``rllib_moeguide``), with the package's handler set up."""
    _configure()
    return logging.getLogger(name if name.startswith(PACKAGE_LOGGER) else f"{PACKAGE_LOGGER}.{name}")


#: MuJoCo's warnings about the model files Gymnasium ships (each HalfCheetah-v5 built prints the first and appends it
#: to a MUJOCO_LOG.TXT in the working directory): about Gymnasium's XML, nothing a user of ours can change.
_MUJOCO_ROUTINE = ("compiler attribute 'settotalmass' is deprecated",)


def _mujoco_warning(message: str) -> None:
    if not any(text in message for text in _MUJOCO_ROUTINE):
        logging.getLogger("mujoco").warning("MuJoCo: %s", message)


def quiet_mujoco() -> None:
    """MuJoCo's warnings through Python's logging (logger ``mujoco``, WARNING) instead of its own printing and its
    MUJOCO_LOG.TXT in the working directory, without those about Gymnasium's model files (idempotent; a no-op
    without MuJoCo installed). Process-wide: the command-line tools call it, a library import does not."""
    import importlib.util

    if importlib.util.find_spec("mujoco") is None:
        return
    import mujoco

    mujoco.set_mju_user_warning(_mujoco_warning)
