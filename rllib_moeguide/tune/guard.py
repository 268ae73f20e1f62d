"""Stop a sweep whose output's disk is (nearly) full at its last good checkpoints, so that ``--resume`` can finish it.

Without this, a full disk makes every trial's checkpoint save fail with ``OSError: [Errno 28] No space left on
device``; Tune counts that as a trial failure and retries it (``max_failures``), the retries fail the same way, and the
experiment state it writes between them may be truncated -- the sweep ends after minutes of tracebacks and may not
resume. :class:`DiskGuard` (a Tune callback on the driver) prevents and catches it:

* **before it happens**: at every trial result it reads the free space of the experiment's filesystem, and when less
  is free than the next checkpoint of every running trial needs
  (:func:`rllib_moeguide.tune.disk.trial_checkpoint_bytes`, plus the records' margin), it stops the sweep while the
  disk still holds every trial's newest checkpoint whole;
* **when it happened anyway** (another process filled the disk): a trial error whose text is ENOSPC or EDQUOT stops the
  sweep at once instead of letting Tune retry it.

Stopping is Tune's own interrupt (the SIGINT a user's Ctrl-C sends): Tune ends its loop, writes its experiment state
with the trials still unfinished, and ``--resume`` continues them from their newest checkpoints -- exactly as after a
Ctrl-C. The one line that says why is :func:`tripped` (printed by the CLI after Tune returns).
"""

from __future__ import annotations

import errno
import os
import signal
import threading

from ray.tune import Callback

from rllib_moeguide.tune.disk import free_bytes, human

__all__ = ["DiskGuard", "stop_sweep", "tripped", "is_disk_full", "disk_full_line", "RECORDS_MARGIN_BYTES"]

#: Free bytes kept for records, the experiment state and the report besides the checkpoints.
RECORDS_MARGIN_BYTES = 2_000_000
#: errno values that mean "no room": not a trial failure to retry.
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
_DISK_FULL_TEXTS = ("No space left on device", "Disk quota exceeded", "[Errno 28]", "[Errno 122]")

#: The driver's reason for stopping (None: not stopped). Module state: Tune may copy its callbacks.
_TRIPPED: list[str] = []


def stop_sweep(line: str) -> None:
    """Stop this driver's sweep as Ctrl-C does, once, remembering ``line`` as the reason (:func:`tripped`).

    Tune handles SIGINT only when its loop runs in the main thread (the CLI's case); elsewhere (a Tuner fitted in a
    thread of a user's program) the callback raises instead, which ends the loop too, with Tune's last saved state.
    """
    if _TRIPPED:
        return
    _TRIPPED.append(line)
    if threading.current_thread() is not threading.main_thread():
        raise RuntimeError(line)
    os.kill(os.getpid(), signal.SIGINT)  # Tune's interrupt: the loop ends, the trials stay resumable


def tripped() -> str | None:
    """Why the guard stopped the sweep of this process (one line), or None."""
    return _TRIPPED[0] if _TRIPPED else None


def is_disk_full(error: BaseException | str | None) -> bool:
    """Whether an exception (or a trial's error text) is a full disk or an exceeded quota."""
    if error is None:
        return False
    if isinstance(error, BaseException):
        seen = error
        while seen is not None:
            if isinstance(seen, OSError) and seen.errno in DISK_FULL_ERRNOS:
                return True
            seen = seen.__cause__ or seen.__context__
        error = str(error)
    return any(text in error for text in _DISK_FULL_TEXTS)


def disk_full_line(path: str, what: str) -> str:
    """The one line for a full disk at ``path``: what happened, the free space, what to do."""
    return (
        f"{what}: {path} has {human(free_bytes(path))} free. Every trial's newest checkpoint and its episode records "
        "so far are kept; free space on that filesystem, then rerun the same command with --resume"
    )


class DiskGuard(Callback):
    """Stop the sweep (as Ctrl-C does) before the disk under ``path`` fills, or as soon as a trial hits a full disk.

    Args:
        path: The experiment directory (local).
        checkpoint_bytes: The largest checkpoint one trial writes (its estimate).
    """

    def __init__(self, path: str, checkpoint_bytes: int) -> None:
        self.path = path
        self.checkpoint_bytes = int(checkpoint_bytes)

    def on_trial_result(self, iteration, trials, trial, result, **info):
        running = sum(1 for t in trials if t.status == "RUNNING") or 1
        needed = running * self.checkpoint_bytes + RECORDS_MARGIN_BYTES
        free = free_bytes(self.path)
        if free < needed:
            stop_sweep(
                f"disk nearly full: {self.path} has {human(free)} free, the next checkpoints of {running} running "
                f"trial(s) need ~{human(needed)}; the sweep stopped at its last checkpoints (every trial's newest "
                "checkpoint and episode records kept). Free space on that filesystem, then rerun the same command "
                "with --resume"
            )

    def _check_error(self, trial) -> None:
        try:
            text = trial.get_error()
        except Exception:  # noqa: BLE001 - the error file itself may not have been written (a full disk)
            text = None
        error = text if text is not None else getattr(trial, "error_msg", None)
        if is_disk_full(error):
            stop_sweep(disk_full_line(self.path, f"trial {trial.trial_id} could not write (a full disk or quota)"))

    def on_trial_recover(self, iteration, trials, trial, **info):
        self._check_error(trial)

    def on_trial_error(self, iteration, trials, trial, **info):
        self._check_error(trial)
