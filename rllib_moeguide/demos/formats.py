"""The demonstration file formats: ``.npz``, ``.csv`` / ``.parquet`` and local Minari datasets read into checked
``(states, lengths)`` arrays, every problem a :class:`DemoFormatError` naming the file and what is wrong (the formats
themselves: :mod:`rllib_moeguide.demos.io`)."""

from __future__ import annotations

import csv
import os
import re
import zipfile
from collections.abc import Sequence

import numpy as np

from rllib_moeguide.checks import float32_overflow

__all__ = [
    "DEMO_EXTENSIONS",
    "MINARI_PREFIX",
    "DemoFormatError",
    "extension",
    "natural_key",
    "read_file",
    "read_minari",
    "stack_episodes",
]

DEMO_EXTENSIONS = (".npz", ".csv", ".parquet")
MINARI_PREFIX = "minari:"


class DemoFormatError(ValueError):
    """A demonstration file (or array) cannot be used; the message names file and problem."""


def natural_key(key: str) -> list:
    """A key that sorts ``episode_2`` before ``episode_10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", key)]


def read_minari(dataset_id: str) -> tuple[np.ndarray, np.ndarray]:
    """``(states, lengths)``: the observations of every episode of a local Minari dataset (all T+1 of them)."""
    source = f"{MINARI_PREFIX}{dataset_id}"
    try:
        import minari
    except ImportError:
        raise DemoFormatError(
            f"{source}: the minari package is not installed (pip install 'rllib-moeguide[minari]')"
        ) from None
    try:
        dataset = minari.load_dataset(dataset_id, download=False)
    except Exception as err:  # minari raises FileNotFoundError / ValueError / its own errors
        raise DemoFormatError(
            f"{source}: cannot open the local Minari dataset ({type(err).__name__}: {err}); nothing is downloaded"
        ) from None
    named = []
    for episode in dataset.iterate_episodes():
        if not isinstance(episode.observations, np.ndarray):
            raise DemoFormatError(
                f"{source}: episode {episode.id} has {type(episode.observations).__name__} observations; only "
                "flat Box observations are supported"
            )
        named.append((f"episode {episode.id}", episode.observations))
    return stack_episodes(named, source)


def extension(path: str) -> str:
    """``path``'s demonstration format (its extension), or a DemoFormatError naming the allowed ones."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in DEMO_EXTENSIONS:
        raise DemoFormatError(
            f"{path}: unknown demonstration file extension {ext or '(none)'!r}; allowed: {list(DEMO_EXTENSIONS)}"
        )
    return ext


def read_file(path: str) -> tuple[np.ndarray, np.ndarray, int | None]:
    """``(states, lengths, frame spacing)`` of a ``.npz`` / ``.csv`` / ``.parquet`` file (spacing: the env steps between
    an episode's rows where the file says -- its ``step`` column --, 1 for ``.npz``; None if uneven)."""
    ext = extension(path)
    if os.path.getsize(path) == 0:
        raise DemoFormatError(f"{path}: file is empty")
    reader = {".npz": _read_npz, ".csv": _read_csv, ".parquet": _read_parquet}[ext]
    states, lengths, *spacing = reader(path)
    return states, lengths, spacing[0] if spacing else 1


def _read_npz(path: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            keys = sorted(archive.files, key=natural_key)
            if not keys:
                raise DemoFormatError(f"{path}: the .npz archive holds no arrays (expected one per episode)")
            named = [(f"array {key!r}", archive[key]) for key in keys]
    except DemoFormatError:
        raise
    except ValueError as err:  # object arrays refused by allow_pickle=False
        raise DemoFormatError(f"{path}: cannot read arrays ({err}); episodes must be numeric arrays") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as err:
        raise DemoFormatError(f"{path}: corrupt or truncated .npz file ({type(err).__name__}: {err})") from None
    return stack_episodes(named, path)


def stack_episodes(named: Sequence[tuple[str, np.ndarray]], source: str) -> tuple[np.ndarray, np.ndarray]:
    """``(states, lengths)`` of named episode arrays, each checked: numeric, 2-D, one width, float32-safe, no inf."""
    if len(named) == 0:
        raise DemoFormatError(f"{source}: no episodes")
    arrays = []
    width = None
    for name, array in named:
        array = np.asarray(array)
        if array.dtype.kind not in "biuf":
            raise DemoFormatError(f"{source}: {name} has non-numeric dtype {array.dtype}; states must be numbers")
        if array.ndim != 2:
            raise DemoFormatError(
                f"{source}: {name} has shape {array.shape}; each episode must be 2-D (steps, obs_dim)"
            )
        if array.shape[1] == 0:
            raise DemoFormatError(
                f"{source}: {name} has shape {array.shape}: no features; each state needs at least one"
            )
        _refuse_float32_overflow(array, f"{source}: {name}, state {{row}}, feature {{col}}")
        if width is None:
            width = array.shape[1]
        elif array.shape[1] != width:
            raise DemoFormatError(
                f"{source}: inconsistent widths across episodes: {named[0][0]} has {width} features, {name} "
                f"has {array.shape[1]}"
            )
        arrays.append(array.astype(np.float32))
    states = np.concatenate(arrays)
    _check_values(states, source)
    if len(states) == 0:
        raise DemoFormatError(f"{source}: all episodes are empty")
    return states, np.array([len(a) for a in arrays], dtype=np.int64)


def _refuse_float32_overflow(values: np.ndarray, where: str) -> None:
    """A DemoFormatError if a value overflows float32; ``where`` names it, with ``{row}`` and ``{col}`` filled in."""
    overflow = float32_overflow(values)
    if overflow is not None:
        row, col, value = overflow
        raise DemoFormatError(
            f"{where.format(row=row, col=col)} is {value:.3g}, which overflows float32 (largest "
            f"{float(np.finfo(np.float32).max):.3g}); rescale that feature"
        )


def _check_values(states: np.ndarray, source: str) -> None:
    if np.isinf(states).any():
        row, col = (int(v[0]) for v in np.nonzero(np.isinf(states)))
        raise DemoFormatError(f"{source}: inf value at state {row}, feature {col}; use NaN for a missing feature")


def _read_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    import pandas as pd

    # pandas pads a short (truncated) last row with NaN, which would pass as "missing
    # features": check every row's field count first.
    try:
        with open(path, newline="") as handle:
            rows = csv.reader(handle)
            header = next(rows, None)
            if header is None:
                raise DemoFormatError(f"{path}: file is empty")
            for line, row in enumerate(rows, start=2):
                if len(row) != len(header) and row:
                    raise DemoFormatError(
                        f"{path}: line {line} has {len(row)} field(s) but the header has {len(header)} "
                        "(truncated or malformed file)"
                    )
    except UnicodeDecodeError:
        raise DemoFormatError(f"{path}: not a text CSV file") from None
    except csv.Error as err:
        raise DemoFormatError(f"{path}: malformed CSV ({err})") from None
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise DemoFormatError(f"{path}: malformed CSV ({err})") from None
    return _frame_to_arrays(frame, path)


def _read_parquet(path: str) -> tuple[np.ndarray, np.ndarray]:
    import pandas as pd

    try:
        frame = pd.read_parquet(path)
    except Exception as err:  # pyarrow raises ArrowInvalid / OSError for damaged files
        raise DemoFormatError(f"{path}: corrupt or truncated parquet file ({type(err).__name__}: {err})") from None
    return _frame_to_arrays(frame, path)


def _frame_to_arrays(frame, path: str) -> tuple[np.ndarray, np.ndarray]:
    import pandas as pd

    columns = [str(c) for c in frame.columns]
    for required in ("episode", "step"):
        if required not in columns:
            raise DemoFormatError(
                f"{path}: missing column {required!r}; expected columns episode, step, obs_0, obs_1, ..."
            )
    obs_columns = [c for c in columns if c not in ("episode", "step")]
    expected = [f"obs_{j}" for j in range(len(obs_columns))]
    if sorted(obs_columns, key=natural_key) != expected:
        unexpected = [c for c in obs_columns if c not in expected]
        detail = f"unexpected column(s) {unexpected}" if unexpected else f"columns {obs_columns}"
        raise DemoFormatError(f"{path}: {detail}; state columns must be obs_0 ... obs_{{d-1}} with no holes")
    if not obs_columns:
        raise DemoFormatError(f"{path}: no state columns obs_0, obs_1, ...")
    if len(frame) == 0:
        raise DemoFormatError(f"{path}: no rows")
    for column in ["episode", "step", *expected]:
        if not pd.api.types.is_numeric_dtype(frame[column]):
            bad = frame[column][pd.to_numeric(frame[column], errors="coerce").isna() & frame[column].notna()]
            example = f" (e.g. {bad.iloc[0]!r} in row {bad.index[0]})" if len(bad) else ""
            raise DemoFormatError(f"{path}: column {column!r} is not numeric{example}")
    for column in ("episode", "step"):
        if frame[column].isna().any():
            raise DemoFormatError(f"{path}: column {column!r} has empty values")
    duplicated = frame.duplicated(["episode", "step"])
    if duplicated.any():
        episode, step = (frame.loc[duplicated, column].iloc[0] for column in ("episode", "step"))
        raise DemoFormatError(f"{path}: duplicate (episode, step) = ({episode}, {step})")
    for column in ("episode", "step"):
        values = frame[column].to_numpy(dtype=np.float64)
        fractional = values != np.round(values)
        if fractional.any():
            raise DemoFormatError(
                f"{path}: column {column!r} must hold integers, got {float(values[fractional][0])!r} in row "
                f"{int(np.flatnonzero(fractional)[0])}"
            )
    frame = frame.sort_values(["episode", "step"], kind="stable")
    wide = frame[expected].to_numpy(dtype=np.float64)
    _refuse_float32_overflow(wide, f"{path}: state {{row}}, feature {{col}} (column obs_{{col}})")
    states = wide.astype(np.float32)
    _check_values(states, path)
    _, lengths = np.unique(frame["episode"].to_numpy(), return_counts=True)
    return states, lengths.astype(np.int64), _step_spacing(frame["episode"].to_numpy(), frame["step"].to_numpy())


def _step_spacing(episodes: np.ndarray, steps: np.ndarray) -> int | None:
    """The env steps between consecutive rows of an episode, if the same throughout the file (1 for single-state
    episodes only), else None."""
    same = episodes[1:] == episodes[:-1]
    gaps = np.unique(np.diff(steps.astype(np.int64))[same])
    if gaps.size == 0:
        return 1
    return int(gaps[0]) if gaps.size == 1 else None
