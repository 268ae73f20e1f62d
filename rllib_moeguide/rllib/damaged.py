"""Damaged checkpoints: name the checkpoint and the file that can't be read.

RLlib 2.61 restores a checkpoint from a tree of pickles (``class_and_ctor_args.pkl``,
``state.pkl``, ``algorithm_state.pkl``, ``module_state.pkl``, ...) and JSON metadata. A file
truncated by a full disk or a killed copy surfaces as a bare ``UnpicklingError`` /
``EOFError`` from deep inside RLlib, without a path. :func:`explain_damage` wraps a restore:
if it fails, every file of the checkpoint is read back, and the first that does not load
is named in a :class:`DamagedCheckpointError`. If every file reads, the original error is
re-raised unchanged (the checkpoint is intact; the cause is elsewhere).
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
from collections.abc import Iterator

__all__ = ["DamagedCheckpointError", "damaged_file", "explain_damage"]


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
