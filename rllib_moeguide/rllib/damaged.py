"""Damaged checkpoints: name the checkpoint and the file that can't be read.

RLlib 2.61 restores a checkpoint from a tree of pickles (``class_and_ctor_args.pkl``,
``state.pkl``, ``algorithm_state.pkl``, ``module_state.pkl``, ...) and JSON metadata. A file
truncated by a full disk or a killed copy surfaces as a bare ``UnpicklingError`` /
``EOFError`` from deep inside RLlib, without a path. :func:`explain_damage` wraps a restore:
if it fails, every file of the checkpoint is read back, and the first that does not load
is named in a :class:`DamagedCheckpointError`. If every file reads, the original error is
re-raised unchanged (the checkpoint is intact; the cause is elsewhere).

:func:`newest_usable_checkpoint` picks a trial directory's newest checkpoint whose files all read back, skipping a
damaged newer one with a warning that names the file (what ``rllib_moeguide.render`` and the sweep report's maze
trajectories load).
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import pickle
from collections.abc import Iterator

from rllib_moeguide.log import get_logger

__all__ = ["DamagedCheckpointError", "damaged_file", "explain_damage", "newest_usable_checkpoint"]

logger = get_logger(__name__)


class DamagedCheckpointError(ValueError):
    """A checkpoint file that can't be read back."""


def damaged_file(checkpoint: str) -> tuple[str, str] | None:
    """The first file under ``checkpoint`` that does not load, as ``(relative path, reason)``; None if all do."""
    for root, dirs, files in os.walk(checkpoint):
        dirs.sort()
        for name in sorted(files):
            path = os.path.join(root, name)
            try:
                if name.endswith(".pkl"):
                    with open(path, "rb") as handle:
                        pickle.load(handle)
                elif name.endswith(".json"):
                    with open(path) as handle:
                        json.load(handle)
            except Exception as err:  # noqa: BLE001 - any failure to read back is damage
                return os.path.relpath(path, checkpoint), f"{type(err).__name__}: {err}"
    return None


@contextlib.contextmanager
def explain_damage(checkpoint) -> Iterator[None]:
    """Run a restore of ``checkpoint``; a failure caused by an unreadable file names it."""
    try:
        yield
    except DamagedCheckpointError:
        raise
    except Exception as err:
        path = os.fspath(checkpoint)
        found = damaged_file(path) if os.path.isdir(path) else None
        if found is None:
            raise
        name, reason = found
        raise DamagedCheckpointError(
            f"checkpoint {path!r}: {name} is damaged or truncated ({reason}); restore from another checkpoint "
            f"(Tune keeps the last few per trial) or start the trial afresh"
        ) from err


def _checkpoint_number(path: str) -> int:
    suffix = path.rsplit("_", 1)[-1]
    return int(suffix) if suffix.isdigit() else -1


def newest_usable_checkpoint(trial_dir: str) -> str | None:
    """``trial_dir``'s newest ``checkpoint_*`` whose files all read back; None if it has none.

    A damaged newer checkpoint (a truncated pickle, say) is skipped with a warning naming the file; if every one is
    damaged, a :class:`DamagedCheckpointError` names each checkpoint's bad file.
    """
    found = sorted(
        (p for p in glob.glob(os.path.join(trial_dir, "checkpoint_*")) if os.path.isdir(p)), key=_checkpoint_number
    )
    damaged = []
    for checkpoint in reversed(found):
        bad = damaged_file(checkpoint)
        if bad is None:
            if damaged:
                logger.warning(
                    "%s: using %s instead (%s)",
                    trial_dir,
                    os.path.basename(checkpoint),
                    "; ".join(
                        f"{os.path.basename(c)}/{name} is damaged or truncated ({why})" for c, name, why in damaged
                    ),
                )
            return checkpoint
        damaged.append((checkpoint, *bad))
    if damaged:
        raise DamagedCheckpointError(
            f"{trial_dir!r}: every checkpoint is damaged: "
            + "; ".join(f"{os.path.basename(c)}/{name} ({why})" for c, name, why in damaged)
        )
    return None
