"""What a sweep will write, and whether its output's filesystem can hold it -- checked before Ray starts.

A sweep on a disk that fills up fails late and messily: Tune retries every failed checkpoint save, the report writer
dies in pandas, and a truncated ``experiment_state`` can leave the sweep unresumable. :func:`estimate` predicts the
peak bytes from the plan alone, part by part:

* **checkpoints** -- per trial, Tune keeps the 2 newest (``num_to_keep``) and writes a third before it drops the
  oldest, so up to 3 at the peak (fewer when the run has fewer: one every ``checkpoint_every`` iterations and one at
  the end), each counted at its final size: the learner (the module's actor, twin critics and their targets,
  plus Adam's two moments of actor and critics: ``4 * (P_a + 4 P_c) + 8 * (P_a + 2 P_c)`` bytes for ``P_a`` / ``P_c``
  parameters, measured equal on HalfCheetah-v5's 2 x 256 nets: 1.4 + 1.7 MB) and, where the buffer is checkpointed
  (``store_buffer_in_checkpoints``, a sweep's default), ``min(stop, capacity)`` transitions of
  ``8 * obs + 4 * act + 9`` bytes and the prioritized buffer's sum-tree (``32 * 2**ceil(log2 capacity)`` bytes:
  4.2 MB at capacity 100,000);
* **records** -- per training iteration ~25 KB of Tune's ``result.json``, ``progress.csv`` and event file (measured on
  a SAC trial: 15.5 + 1 + 7.6 KB), and the episode records;
* **report and model cache** -- ~2 MB of tables and figures per sweep, ~0.2 MB per fitted model.

:func:`check_space` turns it into a refusal (one line: path, free space, estimate, the override flag) or a warning
when the estimate takes more than :data:`CLOSE_SHARE` of the free space. Estimates for planning: they are sized to
be on the safe side, not measured on the machine at hand.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass, field

__all__ = [
    "DiskEstimate",
    "estimate",
    "check_space",
    "free_bytes",
    "used_bytes",
    "human",
    "OVERRIDE_FLAG",
    "CLOSE_SHARE",
]

#: The CLI flag that starts a sweep whatever the estimate says.
OVERRIDE_FLAG = "--ignore-disk-space"
#: Warn when the estimate takes more than this share of the free space (the rest of the machine writes too).
CLOSE_SHARE = 0.8
#: Checkpoints on disk per trial at the peak: Tune's num_to_keep (2) plus the one being written.
CHECKPOINTS_AT_PEAK = 3
RECORD_BYTES_PER_ITERATION = 25_000
REPORT_BYTES = 2_000_000
MODEL_BYTES = 200_000
#: Checkpoint files besides the learner and the buffer (connectors, class files, metrics, rllib_checkpoint.json).
CHECKPOINT_OVERHEAD_BYTES = 150_000


@dataclass
class DiskEstimate:
    """Peak bytes a sweep writes under its output, by part (``parts``: name -> bytes)."""

    parts: dict[str, int] = field(default_factory=dict)
    #: The largest single checkpoint of one trial (what the next save of a running trial needs).
    checkpoint_bytes: int = 0

    @property
    def total(self) -> int:
        return int(sum(self.parts.values()))

    def line(self) -> str:
        return (
            f"~{human(self.total)} on disk at the peak ("
            + ", ".join(f"{name} {human(size)}" for name, size in self.parts.items())
            + ")"
        )


def human(size: float) -> str:
    """Bytes as ``12.3 MB`` (decimal units, as ``df -H``)."""
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(size) < 1000 or unit == "TB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1000
    return f"{size:.1f} TB"  # pragma: no cover


def _mlp_parameters(widths: list[int]) -> int:
    return sum(a * b + b for a, b in zip(widths[:-1], widths[1:]))


_SPACES: dict[str, tuple[int, int]] = {}


def _dims(config) -> tuple[int, int] | None:
    """(observation width, action width) of a trial's env, made once per env in a process; None if unknown."""
    env = config._pretrain_base_env or config.env
    if not isinstance(env, str):
        return None
    key = env + repr(sorted(dict(config.env_config or {}).items()))
    if key not in _SPACES:
        import gymnasium as gym
        import numpy as np

        try:
            made = gym.make(env, **dict(config.env_config or {}))
        except Exception:  # noqa: BLE001 - RLlib reports the env's own error when it builds it
            return None
        try:
            obs = int(np.prod(made.observation_space.shape or (1,)))
            space = made.action_space
            act = int(np.prod(space.shape)) if getattr(space, "shape", None) else int(getattr(space, "n", 1))
        finally:
            made.close()
        _SPACES[key] = (obs, act)
    return _SPACES[key]


def trial_checkpoint_bytes(config, stop: int) -> int:
    """The final checkpoint's size of one SAC trial (learner + its checkpointed buffer), per the module docstring."""
    dims = _dims(config)
    if dims is None:
        return 10_000_000  # an env given as a class: a generous default
    obs, act = dims
    hidden = list((config.model_config or {}).get("fcnet_hiddens") or [256, 256])
    actor = _mlp_parameters([obs, *hidden, 2 * act])
    critic = _mlp_parameters([obs + act, *hidden, 1])
    learner = 4 * (actor + 4 * critic) + 8 * (actor + 2 * critic)
    buffer = 0
    if getattr(config, "store_buffer_in_checkpoints", False):
        rb = dict(getattr(config, "replay_buffer_config", None) or {})
        capacity = int(rb.get("capacity", 1_000_000))
        buffer = min(stop, capacity) * (8 * obs + 4 * act + 9)
        if "Prioritized" in str(rb.get("type", "")):
            buffer += 32 * (1 << max(0, (capacity - 1).bit_length()))
    return learner + buffer + CHECKPOINT_OVERHEAD_BYTES


def estimate(spec, stop: int) -> DiskEstimate:
    """The peak bytes of running ``spec``'s trials to ``stop`` env steps (see the module docstring)."""
    from rllib_moeguide.tune.sweep import validated_config

    checkpoints = records = largest = 0
    models = set()
    for trial in spec.trials:
        config = validated_config(trial)
        per_iteration = int(getattr(config, "min_sample_timesteps_per_iteration", None) or 1000)
        iterations = math.ceil(stop / max(per_iteration, 1))
        records += iterations * RECORD_BYTES_PER_ITERATION + 100 * max(1, stop // 100)  # + episodes.csv rows
        every = int(getattr(spec, "checkpoint_every", 0) or 0)
        written = (iterations // every + (1 if iterations % every else 0)) if every else 1  # + the one at the end
        at_peak = min(CHECKPOINTS_AT_PEAK, max(1, written))
        one = trial_checkpoint_bytes(config, stop) if spec.algorithm == "sac" else 5_000_000
        checkpoints += at_peak * one
        largest = max(largest, one)
        if config.uses_similarity:
            models.add(repr(sorted((trial["sections"].get("moe_guide") or {}).items())))
    return DiskEstimate(
        {
            "checkpoints": checkpoints,
            "records": records,
            "report": REPORT_BYTES,
            "model cache": MODEL_BYTES * len(models),
        },
        checkpoint_bytes=largest,
    )


def free_bytes(path: str) -> int:
    """Free bytes on the filesystem that holds ``path`` (or its nearest existing parent)."""
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    return int(shutil.disk_usage(probe).free)


def used_bytes(path: str) -> int:
    """Bytes of the files under ``path`` (0 when it does not exist)."""
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:
                continue
    return total


def check_space(path: str, needed: DiskEstimate, already: int = 0) -> tuple[str | None, str | None]:
    """``(refusal, warning)`` for writing ``needed`` under ``path`` of which ``already`` bytes are written (a resumed
    sweep's): a refusal when the rest does not fit in the free space, a warning when it takes more than
    :data:`CLOSE_SHARE` of it; each one line."""
    free = free_bytes(path)
    more = max(0, needed.total - already)
    said = f"{path}: {human(free)} free, the sweep needs {needed.line()}" + (
        f", {human(already)} of it written already" if already else ""
    )
    if more > free:
        return (
            f"{said} -- not enough space: free some, give --output on another filesystem, or start anyway with "
            f"{OVERRIDE_FLAG}",
            None,
        )
    if more > CLOSE_SHARE * free:
        return None, f"{said} -- close to full (more than {CLOSE_SHARE:.0%} of the free space)"
    return None, None
