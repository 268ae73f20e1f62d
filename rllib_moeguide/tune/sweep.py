"""Sweep files: YAML -> validated, expanded trial specs -> ``MoEGuideConfig`` objects.

A sweep file (see ``tune_configs/``)::

    name: quickstart                  # output sub-directory and Tune experiment name
    algorithm: sac                    # sac (default: MoEGuideConfig) or ppo (MoEGuidePPOConfig); one per file
    description: free text
    stop_env_steps: 20000             # env steps per trial (scaled by --budget)
    seeds: [0, 1]                     # shorthand for debugging: {seed: {grid_search: [...]}}
    checkpoint_every: 5               # training iterations between checkpoints
    max_failures: 2                   # a crashed trial restarts from its last checkpoint
    max_concurrent: 2                 # trials at once (--max-concurrent overrides)
    final_episodes: 100               # final figures: mean over each trial's last N episodes (paper: 100)
    reading: free text                # printed after the run's numbers: what they mean, what to run next
    imports: [my_models.py]           # optional: modules (names, or .py files beside the sweep file) imported first,
                                      # in the driver and in every trial -- e.g. a SimilarityModel of your own
    base:                             # builder sections of MoEGuideConfig, one-to-one
      environment: {env: Swimmer-v5}
      env_runners: {num_env_runners: 0}
      training: {train_batch_size_per_learner: 256}
      moe_guide: {demos: "shipped:Swimmer-v5", gap: 5, l_min: 0.01, l_max: 0.1}
    variants:                         # optional: each merged onto base (same sections)
      - label: ER-only
        moe_guide: {method: er}
      - label: MoE-GUIDE
        moe_guide: {method: moe_guide, decay: {grid_search: [0.999995, 0.999999]}}

Every section maps onto the builder of the same name (``config.moe_guide(**kwargs)``,
``config.training(**kwargs)``, ...), so keys are exactly the builder arguments. Any leaf
may be ``{grid_search: [...]}``; a sweep is the union over variants of the cartesian
product of its grids (and seeds). Unknown sections or keys, wrong types and impossible
values are errors here, before Ray starts: each trial's config is built and validated (the file's own checks are
:mod:`rllib_moeguide.tune.sweep_schema`).
"""

from __future__ import annotations

import copy
import itertools
import json
import os
import re
from collections.abc import Iterable, Sequence
from typing import Any

import yaml

from rllib_moeguide.methods import DEFAULT_METHOD
from rllib_moeguide.tune.sweep_schema import (
    ALGORITHMS,
    DEFAULT_ALGORITHM,
    SECTIONS,
    SweepError,
    check_envs_and_demos,
    check_top_level,
    check_unique,
    config_class,
    trial_label,
)

__all__ = [
    "SweepError",
    "SweepSpec",
    "load_sweep",
    "build_config",
    "validated_config",
    "config_class",
    "ALGORITHMS",
    "rescale_schedules",
    "set_cpus_per_trial",
    "main_bundle_cpus",
    "SCHEDULE_KEYS",
    "SECTIONS",
    "trial_label",
]

#: ``.moe_guide(...)`` keys that are step-based schedules tied to the run's length, which
#: ``--budget F`` rescales so a shortened run ends where the paper's would: the decay
#: ``decay -> decay**(1/F)`` (beta at the last step stays beta0 * decay**T), the
#: pretraining phase ``pretrain_steps -> round(pretrain_steps * F)`` and the run length the
#: ``"auto"`` values of both are sized to, ``planned_env_steps -> round(planned_env_steps * F)``.
SCHEDULE_KEYS = ("decay", "pretrain_steps", "planned_env_steps")


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (plain YAML keeps the last silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


class SweepSpec:
    """A validated sweep: its settings and the expanded list of trials."""

    def __init__(self, path: str, raw: dict[str, Any]) -> None:
        self.path = path
        self.raw = raw
        self.name: str = raw["name"]
        #: ``sac`` or ``ppo``: the config class (and Tune trainable) of every trial.
        self.algorithm: str = raw.get("algorithm", DEFAULT_ALGORITHM)
        self.description: str = raw.get("description", "")
        self.stop_env_steps: int = raw["stop_env_steps"]
        self.checkpoint_every: int = raw.get("checkpoint_every", 5)
        self.max_failures: int = raw.get("max_failures", 2)
        self.max_concurrent: int | None = raw.get("max_concurrent")
        #: Each trial's final figures = the mean over its last this many episodes (the paper: 100).
        self.final_episodes: int = raw.get("final_episodes", 100)
        #: Printed after the run's numbers (rllib_moeguide.tune.summary): what they mean, what to run next.
        self.reading: str = raw.get("reading", "")
        self.trials: list[dict[str, Any]] = []

    def scaled_stop(self, budget: float) -> int:
        """Env steps per trial for ``--budget`` (a fraction of the file's budget, at least 1 step)."""
        return max(1, int(round(self.stop_env_steps * budget)))


def load_sweep(path: str, *, validate_configs: bool = True, seeds: Sequence[int] | None = None) -> SweepSpec:
    """Read, check and expand a sweep file (no Ray needed; no worker starts).

    ``seeds``: run these seeds instead of the file's ``seeds`` (the CLI's ``--seeds``; the
    same checks apply), e.g. to repeat a result on seeds it was not tuned on.

    Raises:
        SweepError: naming the file, the key and what is allowed.
    """
    if not os.path.isfile(path):
        raise SweepError(f"sweep file {path!r} does not exist")
    try:
        with open(path) as handle:
            raw = yaml.load(handle, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as err:
        raise SweepError(f"{path}: not valid YAML ({err})") from None
    if not isinstance(raw, dict):
        raise SweepError(f"{path}: the top level must be a mapping of settings, got {type(raw).__name__}")
    if seeds is not None:
        raw["seeds"] = list(seeds)
    check_top_level(path, raw)
    imports = _resolve_imports(path, raw.get("imports") or [])
    import_extensions(imports, where=f"{path}: imports")
    spec = SweepSpec(path, raw)
    spec.trials = list(_expand(path, raw))
    for trial in spec.trials:
        if imports:
            trial["imports"] = imports
    if not spec.trials:
        raise SweepError(f"{path}: the sweep expands to no trials")
    check_unique(path, spec.trials)
    if validate_configs:
        configs = []
        for trial in spec.trials:
            try:
                configs.append(validated_config(trial))
            except (ValueError, TypeError) as err:
                raise SweepError(f"{path}: trial {trial_label(trial)!r}: {err}") from None
        check_envs_and_demos(path, spec.trials, configs)
    return spec


def _resolve_imports(path: str, imports: list) -> list[str]:
    """``imports:`` entries as the trials import them: a ``.py`` file as an absolute path (relative ones are
    taken beside the
    sweep file), anything else as a module name."""
    resolved = []
    for entry in imports:
        if not isinstance(entry, str) or not entry:
            raise SweepError(f"{path}: imports entries must be module names or .py file paths, got {entry!r}")
        if entry.endswith(".py"):
            full = entry if os.path.isabs(entry) else os.path.join(os.path.dirname(os.path.abspath(path)), entry)
            if not os.path.isfile(full):
                raise SweepError(f"{path}: imports: file {entry!r} does not exist (looked for {full})")
            entry = full
        resolved.append(entry)
    return resolved


_IMPORTED: dict[str, Any] = {}


def import_extensions(imports: Sequence[str], where: str = "imports") -> None:
    """Import each module name or ``.py`` file once per process (what registers a user's similarity model or env).

    Raises:
        SweepError: an import failed (naming the entry and the error).
    """
    import importlib
    import importlib.util
    import sys

    for entry in imports:
        if entry in _IMPORTED:
            continue
        try:
            if entry.endswith(".py"):
                name = "rllib_moeguide_user_" + re.sub(r"\W", "_", os.path.splitext(os.path.basename(entry))[0])
                spec = importlib.util.spec_from_file_location(name, entry)
                module = importlib.util.module_from_spec(spec)
                sys.modules[name] = module  # classes defined there must be found by name (dataclasses, pickle)
                spec.loader.exec_module(module)
            else:
                module = importlib.import_module(entry)
        except Exception as err:  # noqa: BLE001 - any error of the user's module, reported with its entry
            if entry.endswith(".py"):
                sys.modules.pop(name, None)
            raise SweepError(f"{where}: {entry!r} failed to import: {type(err).__name__}: {err}") from None
        _IMPORTED[entry] = module


def _grid_leaves(tree: dict, prefix: tuple = ()) -> Iterable[tuple[tuple, list]]:
    for key, value in tree.items():
        if isinstance(value, dict) and set(value) == {"grid_search"}:
            yield prefix + (key,), value["grid_search"]
        elif isinstance(value, dict):
            yield from _grid_leaves(value, prefix + (key,))


def _set(tree: dict, keys: tuple, value: Any) -> None:
    for key in keys[:-1]:
        tree = tree[key]
    tree[keys[-1]] = value


def _merge(base: dict, override: dict) -> dict:
    merged = copy.deepcopy(base)
    for section, settings in override.items():
        merged.setdefault(section, {}).update(copy.deepcopy(settings))
    return merged


def _expand(path: str, raw: dict) -> Iterable[dict[str, Any]]:
    variants = raw.get("variants") or [{}]
    seeds = raw.get("seeds")
    for i, variant in enumerate(variants):
        sections = _merge(raw["base"], {k: v for k, v in variant.items() if k != "label"})
        # The run's length, which the "auto" decay and pretraining phase are sized to (the default recipe).
        sections.setdefault("moe_guide", {}).setdefault("planned_env_steps", raw["stop_env_steps"])
        if seeds is not None:
            sections.setdefault("debugging", {})["seed"] = {"grid_search": list(seeds)}
        leaves = list(_grid_leaves(sections))
        for values in itertools.product(*[choices for _, choices in leaves]):
            trial = copy.deepcopy(sections)
            setting = {}
            for (keys, _), value in zip(leaves, values):
                _set(trial, keys, value)
                setting[".".join(keys)] = value
            label = variant.get("label") or str(trial.get("moe_guide", {}).get("method", DEFAULT_METHOD))
            if "label" not in variant:
                setting.pop("moe_guide.method", None)  # already the label
            yield {
                "label": label,
                "variant": i,
                "setting": setting,
                "sections": trial,
                "algorithm": raw.get("algorithm", DEFAULT_ALGORITHM),
            }


def rescale_schedules(spec: SweepSpec, budget: float) -> list[dict[str, tuple]]:
    """Rescale every trial's :data:`SCHEDULE_KEYS` for ``--budget budget`` (in place); returns per trial ``{key:
    (old, new)}``.

    Keys a trial does not set are rescaled from their defaults (the section's ``FIELDS``);
    ``pretrain_steps`` 0 (off) stays 0, and a phase that would round to 0 steps keeps 1;
    ``"auto"`` values stay ``"auto"`` and follow ``planned_env_steps``, which is rescaled.
    The rescaled trials are validated again.

    Raises:
        SweepError: a rescaled trial is invalid (naming it).
    """
    from rllib_moeguide.rllib.fields import AUTO, FIELDS

    changes = []
    for trial in spec.trials:
        section = trial["sections"].setdefault("moe_guide", {})
        changed = {}
        decay = section.get("decay", FIELDS["decay"].default)
        if budget != 1 and decay not in (1, AUTO):
            section["decay"] = float(decay) ** (1.0 / budget)
            changed["decay"] = (decay, section["decay"])
        for key in ("pretrain_steps", "planned_env_steps"):
            steps = section.get(key, FIELDS[key].default)
            if budget != 1 and steps not in (0, None, AUTO):
                section[key] = max(1, int(round(steps * budget)))
                changed[key] = (steps, section[key])
        changes.append(changed)
        try:
            validated_config(trial)
        except (ValueError, TypeError) as err:
            raise SweepError(f"{spec.path}: trial {trial_label(trial)!r} after --budget {budget}: {err}") from None
    return changes


_VALIDATED: dict[str, Any] = {}


def validated_config(trial: dict[str, Any]):
    """``build_config(trial)``, validated; built and validated once per process and trial spec (a copy is returned).

    The driver validates every trial when the sweep file is loaded and asks Tune for each
    trial's resources later; both use the one build.
    """
    key = json.dumps(
        [trial.get("algorithm", DEFAULT_ALGORITHM), trial["sections"], trial.get("imports")],
        sort_keys=True,
        default=repr,
    )  # all build_config reads
    if key not in _VALIDATED:
        config = build_config(trial)
        config.validate()
        _VALIDATED[key] = config
    return _VALIDATED[key].copy(copy_frozen=False)


def build_config(trial: dict[str, Any]):
    """The ``MoEGuideConfig`` of one expanded trial (builders called section by section), not validated.

    A sweep's trials keep their replay buffer in their checkpoints (``training:
    {store_buffer_in_checkpoints: false}`` turns it off), so a trial resumed with ``--resume``
    or restarted after a failure learns on from the buffer it had; Tune keeps a trial's two
    latest checkpoints only, so at most two copies of a buffer are on disk per trial.
    """
    import_extensions(trial.get("imports") or [])  # a trial process imports what the sweep file lists before building
    algorithm = trial.get("algorithm", DEFAULT_ALGORITHM)
    config = config_class(algorithm)()
    if algorithm == "sac":  # off-policy: the buffer is what a resumed trial learns on from
        config.training(store_buffer_in_checkpoints=True)
    for section in SECTIONS:
        settings = trial["sections"].get(section)
        if settings:
            getattr(config, section)(**settings)
    return config


def main_bundle_cpus(config) -> float:
    """The CPUs of a trial's first resource bundle (its main process, with the local Learner), as Tune is asked them."""
    return config.algo_class.default_resource_request(config).bundles[0].get("CPU", 0)


def set_cpus_per_trial(spec: SweepSpec, cpus: float) -> list[float]:
    """Give every trial ``cpus`` CPUs (in place): its main-process bundle, where the local Learner runs, becomes
    ``cpus``.

    A trial runs torch with as many intra-op threads as whole CPUs in that bundle (see
    :func:`rllib_moeguide.tune.trial._limit_torch_threads`, which reads it through :func:`main_bundle_cpus`), so one
    long trial alone on a small machine can use all of it (``--cpus-per-trial 2`` on 2 cores), where the files'
    small requests (0.2, so that many trials share the machine) give it one thread. RLlib counts that bundle as the
    larger of ``num_cpus_for_main_process`` and, with a local Learner (``num_learners: 0``),
    ``num_cpus_per_learner``: both are set. Only resources change, not the run's maths; Tune then runs as many
    trials at once as fit. Returns each trial's bundle before.
    """
    before = []
    for trial in spec.trials:
        config = validated_config(trial)
        before.append(main_bundle_cpus(config))
        sections = trial["sections"]
        sections.setdefault("resources", {})["num_cpus_for_main_process"] = cpus
        if config.num_learners == 0:
            sections.setdefault("learners", {})["num_cpus_per_learner"] = cpus
        after = main_bundle_cpus(validated_config(trial))
        if after != cpus:  # an RLlib that counts the bundle otherwise
            raise SweepError(
                f"{spec.path}: --cpus-per-trial {cpus:g}: trial {trial_label(trial)!r} would still ask {after:g} CPUs"
            )
    return before
