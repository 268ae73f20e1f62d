"""What a sweep file may say, and the checks that it says only that -- before anything is built or Ray starts.

The vocabulary: the top-level keys (:data:`TOP_LEVEL`), the builder sections (:data:`SECTIONS`: each maps onto the
config builder of the same name, whose keyword arguments are the section's keys, :func:`builder_keys`), the
algorithms (:data:`ALGORITHMS`, :func:`config_class`) and a trial's readable name (:func:`trial_label`). The checks:
top-level keys, sections and grids, one trial per report cell, and every trial's env and demonstrations (the env
exists and can be built, the demonstrations have its observation width). Each raises :class:`SweepError` naming the
file, the key, the bad value and what is allowed; :func:`rllib_moeguide.tune.sweep.load_sweep` runs them in order.
"""

from __future__ import annotations

import inspect
import json
import re
from typing import Any

from rllib_moeguide.checks import is_int

__all__ = [
    "SweepError",
    "TOP_LEVEL",
    "SECTIONS",
    "ALGORITHMS",
    "DEFAULT_ALGORITHM",
    "config_class",
    "builder_keys",
    "trial_label",
    "check_top_level",
    "check_sections",
    "check_grids",
    "check_unique",
    "check_envs_and_demos",
]


class SweepError(ValueError):
    """A sweep file is invalid; the message names the file, the key and what is allowed."""


#: The top-level keys of a sweep file and their types.
TOP_LEVEL = {
    "name": str,
    "algorithm": str,
    "description": str,
    "stop_env_steps": int,
    "seeds": list,
    "checkpoint_every": int,
    "max_failures": int,
    "max_concurrent": int,
    "final_episodes": int,
    "reading": str,
    "imports": list,
    "base": dict,
    "variants": list,
}
_SAFE_NAME = re.compile(r"[A-Za-z0-9._-]+")

#: YAML section -> MoEGuideConfig builder method.
SECTIONS = (
    "environment",
    "env_runners",
    "training",
    "learners",
    "resources",
    "reporting",
    "debugging",
    "fault_tolerance",
    "rl_module",
    "moe_guide",
    "fast_path",
)
#: ``algorithm:`` -> the config class its trials build (module, class name); sections a class has no builder for are
#: refused.
ALGORITHMS = {
    "sac": ("rllib_moeguide.rllib.sac", "MoEGuideConfig"),
    "ppo": ("rllib_moeguide.rllib.ppo", "MoEGuidePPOConfig"),
}
DEFAULT_ALGORITHM = "sac"
# Builder arguments that cannot be expressed in YAML (objects, callables) or that Tune owns.
_REFUSED = {"rl_module": {"rl_module_spec", "algorithm_config_overrides_per_module"}}


def config_class(algorithm: str = DEFAULT_ALGORITHM):
    """The config class of a sweep's ``algorithm:`` (``sac`` -> ``MoEGuideConfig``, ``ppo`` ->
    ``MoEGuidePPOConfig``)."""
    import importlib

    module, name = ALGORITHMS[algorithm]
    return getattr(importlib.import_module(module), name)


def builder_keys(section: str, algorithm: str = DEFAULT_ALGORITHM) -> set[str] | None:
    """Keyword arguments accepted by ``<config class>.<section>`` (over the whole MRO); None if it has no such
    builder."""
    keys: set[str] = set()
    cls_with = [cls for cls in config_class(algorithm).__mro__ if section in cls.__dict__]
    if not cls_with:
        return None
    for cls in cls_with:
        method = cls.__dict__.get(section)
        if method is None:
            continue
        for param in inspect.signature(method).parameters.values():
            if param.kind == param.KEYWORD_ONLY or (param.kind == param.POSITIONAL_OR_KEYWORD and param.name != "self"):
                keys.add(param.name)
    return keys - _REFUSED.get(section, set())


def trial_label(trial: dict[str, Any]) -> str:
    """Readable trial name: label plus the grid values that are not the seed or the env."""
    parts = [trial["label"]]
    parts += [
        f"{k.split('.')[-1]}={v}" for k, v in trial["setting"].items() if k not in ("debugging.seed", "environment.env")
    ]
    return " ".join(parts)


def check_envs_and_demos(path: str, trials: list[dict], configs: list) -> None:
    """Every trial's env exists and its demonstrations have the env's observation width: seconds now, not after
    Ray started.

    Env names are looked up in Gymnasium's registry (which ``import rllib_moeguide`` extends by
    the package's own envs); an unknown name gets the closest registered ids suggested.
    """
    import difflib

    import gymnasium as gym

    widths: dict[str, int | None] = {}
    resettable: dict[str, bool] = {}  # pretraining writes demonstration states into a MuJoCo simulator
    demo_widths: dict[tuple, int] = {}
    for trial, config in zip(trials, configs):
        environment = trial["sections"].get("environment", {})
        env = environment.get("env")
        if not isinstance(env, str):
            continue
        env_config = environment.get("env_config") or {}
        where = f"{path}: trial {trial_label(trial)!r}: env {env!r}"
        made_key = (env, json.dumps(env_config, sort_keys=True, default=str))
        if made_key not in widths:
            if env not in gym.registry:
                close = difflib.get_close_matches(env, list(gym.registry), n=3, cutoff=0.6)
                raise SweepError(
                    f"{where} is not a registered Gymnasium env" + (f"; did you mean {close}?" if close else "")
                )
            try:  # built as RLlib will build it, with the env_config as keyword arguments
                made = gym.make(env, **env_config) if isinstance(env_config, dict) else None
            except Exception as err:  # noqa: BLE001 - any failure of the env's own constructor
                raise SweepError(
                    f"{where} with env_config={env_config!r} cannot be built: {type(err).__name__}: {err}"
                ) from None
            if made is None:
                raise SweepError(f"{where}: env_config must be a mapping of keyword arguments, got {env_config!r}")
            shape = getattr(made.observation_space, "shape", None)
            resettable[made_key] = callable(getattr(made.unwrapped, "set_state", None))
            made.close()
            widths[made_key] = shape[0] if shape is not None and len(shape) == 1 else None
        if config.resolved_pretrain_steps() > 0 and not resettable[made_key]:
            raise SweepError(
                f"{where}: moe_guide pretrain_steps={config.pretrain_steps} resets episodes to demonstration states, "
                "which needs a Gymnasium MuJoCo env (one with set_state); use pretrain_steps: 0 here"
            )
        if (
            widths[made_key] is None
            or config.demos is None
            or config.similarity_model_path is not None
            or not (config.uses_similarity or config.resolved_pretrain_steps())
        ):
            continue
        key = (str(config.demos), config.num_demos, tuple(config.drop_features or ()), config.gap)
        if key not in demo_widths:
            from rllib_moeguide.demos import load_demos

            try:  # what the trial will fit on: the options' data-dependent limits show here
                kept = load_demos(
                    config.demos, gap=config.gap, num_demos=config.num_demos, drop_features=config.drop_features
                )
            except (ValueError, OSError) as err:
                raise SweepError(
                    f"{path}: trial {trial_label(trial)!r}: moe_guide demos={config.demos!r} with "
                    f"gap={config.gap}, "
                    f"num_demos={config.num_demos}, drop_features={config.drop_features}: {err}"
                ) from None
            if len(kept) < 2:
                raise SweepError(
                    f"{path}: trial {trial_label(trial)!r}: moe_guide gap={config.gap} leaves {len(kept)} "
                    "state(s) of "
                    f"{config.demos!r}; the similarity model needs at least 2 (a smaller gap, or more episodes)"
                )
            demo_widths[key] = kept.obs_dim
        if demo_widths[key] != widths[made_key]:
            raise SweepError(
                f"{where} has {widths[made_key]} observation features but demos {config.demos!r} have "
                f"{demo_widths[key]}"
                + (f" after drop_features={config.drop_features}" if config.drop_features else "")
                + ": demonstrations must hold the env's observations"
            )


def check_top_level(path: str, raw: dict) -> None:
    for key, value in raw.items():
        if key not in TOP_LEVEL:
            raise SweepError(f"{path}: unknown top-level key {key!r}; allowed: {sorted(TOP_LEVEL)}")
        expected = TOP_LEVEL[key]
        if not isinstance(value, expected) or isinstance(value, bool):
            names = expected.__name__ if isinstance(expected, type) else " or ".join(t.__name__ for t in expected)
            raise SweepError(f"{path}: {key} must be a {names}, got {value!r}")
    for key in ("name", "stop_env_steps", "base"):
        if key not in raw:
            raise SweepError(f"{path}: missing required key {key!r}")
    if not _SAFE_NAME.fullmatch(raw["name"]) or raw["name"] in (".", ".."):
        raise SweepError(
            f"{path}: name must be one safe path component (letters, digits, '.', '_', '-'; not '.' or '..'), "
            f"got {raw['name']!r}"
        )
    for key in ("stop_env_steps", "checkpoint_every", "final_episodes"):
        if key in raw and raw[key] < 1:
            raise SweepError(f"{path}: {key} must be >= 1, got {raw[key]}")
    if raw.get("max_failures", 0) < 0:
        raise SweepError(f"{path}: max_failures must be >= 0, got {raw['max_failures']}")
    if "max_concurrent" in raw and raw["max_concurrent"] < 1:
        raise SweepError(f"{path}: max_concurrent must be >= 1, got {raw['max_concurrent']}")
    if "seeds" in raw and (not raw["seeds"] or not all(is_int(s) for s in raw["seeds"])):
        raise SweepError(f"{path}: seeds must be a non-empty list of integers, got {raw['seeds']!r}")
    if "seeds" in raw and len(set(raw["seeds"])) != len(raw["seeds"]):
        raise SweepError(
            f"{path}: seeds lists {sorted({s for s in raw['seeds'] if raw['seeds'].count(s) > 1})} more than "
            "once (duplicate trials)"
        )
    algorithm = raw.get("algorithm", DEFAULT_ALGORITHM)
    if algorithm not in ALGORITHMS:
        raise SweepError(f"{path}: algorithm must be one of {sorted(ALGORITHMS)}, got {algorithm!r}")
    check_sections(path, "base", raw["base"], algorithm)
    for i, variant in enumerate(raw.get("variants", [])):
        if not isinstance(variant, dict):
            raise SweepError(f"{path}: variants[{i}] must be a mapping of sections, got {variant!r}")
        check_sections(path, f"variants[{i}]", {k: v for k, v in variant.items() if k != "label"}, algorithm)
        if "label" in variant and not isinstance(variant["label"], str):
            raise SweepError(f"{path}: variants[{i}].label must be a string, got {variant['label']!r}")


def check_unique(path: str, trials: list[dict]) -> None:
    """Each report cell (row = label + grid setting, column = env) holds one trial per seed."""
    seen: dict[tuple, int] = {}
    for trial in trials:
        sections = trial["sections"]
        key = (
            trial_label(trial),
            str(sections.get("environment", {}).get("env")),
            str(sections.get("debugging", {}).get("seed")),
        )
        if key in seen:
            raise SweepError(
                f"{path}: two trials are both {key[0]!r} on env {key[1]} with seed {key[2]} (variants {seen[key]} and "
                f"{trial['variant']}): the report would merge them into one row; give the variants distinct labels"
            )
        seen[key] = trial["variant"]


def check_sections(path: str, where: str, sections: dict, algorithm: str) -> None:
    for section, settings in sections.items():
        if section not in SECTIONS:
            raise SweepError(
                f"{path}: {where}: unknown section {section!r}; allowed: {list(SECTIONS)} (and 'label' in variants)"
            )
        if not isinstance(settings, dict):
            raise SweepError(f"{path}: {where}.{section} must be a mapping of builder arguments, got {settings!r}")
        allowed = builder_keys(section, algorithm)
        if allowed is None:
            raise SweepError(
                f"{path}: {where}: section {section!r} does not apply to algorithm {algorithm!r} "
                f"({config_class(algorithm).__name__} has no .{section}())"
            )
        for key, value in settings.items():
            if key not in allowed:
                raise SweepError(f"{path}: {where}.{section}: unknown key {key!r}; allowed: {sorted(allowed)}")
            check_grids(path, f"{where}.{section}.{key}", value)


def check_grids(path: str, where: str, value: Any) -> None:
    """Every ``{grid_search: [...]}``, at any depth, is the only key of its mapping and a non-empty list."""
    if not isinstance(value, dict):
        return
    if "grid_search" in value:
        if set(value) != {"grid_search"} or not isinstance(value["grid_search"], list) or not value["grid_search"]:
            raise SweepError(
                f"{path}: {where}: grid_search must be the only key and a non-empty list (an empty grid would "
                "drop the trials)"
            )
        return
    for key, inner in value.items():
        check_grids(path, f"{where}.{key}", inner)
