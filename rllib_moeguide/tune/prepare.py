"""The driver's data work for a sweep: every trial's similarity model and demonstrations, handed over by value.

On a Ray cluster whose nodes share no filesystem, a trial on another node can't read the
demonstration file, a saved model or ``OUTPUT/model_cache/`` by path. So the driver does the
data work once, before any trial starts:

* it resolves and reads every trial's demonstrations and fits (or loads from its cache, or
  from ``similarity_model_path``) each distinct similarity model, with its ``"auto"``
  thresholds resolved -- trials that differ only in seed, decay, method weight, ... share one;
* it publishes each result -- the model (tens of KB) and, for pretraining, the demonstration
  states (at most a few MB) -- in the Ray cluster's key-value store (GCS), under a key derived
  from what the trial's ``.moe_guide`` section and env say;
* each trial's spec carries that key (``trial["prepared"]``); the trial fetches the payload
  and reads no file of its own (:func:`rllib_moeguide.tune.trial.trial_config`).

Keys depend on the spec, not on the payload, so a ``--resume`` from a fresh driver publishes
the same keys again before Tune restores the trials.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import time
from typing import Any

from rllib_moeguide.log import get_logger

__all__ = ["PREPARED", "model_cache_dir", "prepare_trials", "publish", "fetch", "apply_payload"]

logger = get_logger(__name__)

#: Key of the trial spec that names its payload in the cluster's key-value store.
PREPARED = "prepared"
_NAMESPACE = "rllib_moeguide"


def model_cache_dir(output: str | None = None) -> str:
    """Where fitted similarity models are cached (not created here): ``OUTPUT/model_cache`` beside a local ``--output``,
    else -- no output, or a URI (``s3://``, ``gs://``, ``file://`` ...) --
    ``$XDG_CACHE_HOME/rllib_moeguide/model_cache``
    (``~/.cache`` when unset): the cache lives on the driver only, trials get their models by value."""
    from rllib_moeguide.tune.storage import is_uri

    if output is not None and not is_uri(output):
        return os.path.join(output, "model_cache")
    return os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "rllib_moeguide", "model_cache"
    )


def _key(trial: dict[str, Any]) -> str:
    sections = trial["sections"]
    what = {"moe_guide": sections.get("moe_guide", {}), "env": sections.get("environment", {}).get("env")}
    return "prepared-" + hashlib.sha256(json.dumps(what, sort_keys=True, default=repr).encode()).hexdigest()[:24]


def prepare_trials(trials: list[dict[str, Any]], cache_dir: str) -> dict[str, bytes]:
    """Fit/load what every trial needs (once per distinct section); sets ``trial[PREPARED]`` where a trial needs
    anything.

    Returns:
        ``{key: payload}``: pickled ``{"similarity": SimilarityReward state or None,
        "demos": {"states", "episode_lengths", "source"} or None}`` for :func:`publish`.
    """
    from rllib_moeguide.rllib.pieces import build_similarity_reward, load_section_demos
    from rllib_moeguide.tune.sweep import validated_config

    payloads: dict[str, bytes] = {}
    distinct = {}
    for trial in trials:
        config = validated_config(trial)
        needs_model = config.uses_similarity
        needs_demos = config.resolved_pretrain_steps() > 0
        if not (needs_model or needs_demos):
            trial.pop(PREPARED, None)
            continue
        key = _key(trial)
        trial[PREPARED] = key
        distinct.setdefault(key, (config, needs_model, needs_demos))
    if distinct:
        logger.info(
            f"MoE-GUIDE: preparing {len(distinct)} distinct similarity model(s) / demonstration set(s) on the driver "
            "(trials receive them by value and read no file)"
        )
    for i, (key, (config, needs_model, needs_demos)) in enumerate(distinct.items()):
        start = time.perf_counter()
        if config.similarity_cache_dir is None:
            config.moe_guide(similarity_cache_dir=cache_dir)
        # Read here only for pretraining; the fit and "auto" thresholds read them themselves when they need them.
        demos = load_section_demos(config) if needs_demos else None
        similarity = build_similarity_reward(config, demos) if needs_model else None
        payload = {
            "similarity": None if similarity is None else similarity.get_state(),
            "demos": None
            if not needs_demos
            else {
                "states": demos.states,
                "episode_lengths": demos.episode_lengths,
                "source": demos.source,
                "unobserved": demos.unobserved,
                "frame_spacing": demos.frame_spacing,
            },
        }
        payloads[key] = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
        logger.info(
            f"MoE-GUIDE: [{i + 1}/{len(distinct)}] prepared {key} ({len(payloads[key]) / 1024:.0f} KB, "
            f"{time.perf_counter() - start:.1f} s)"
        )
    return payloads


def publish(payloads: dict[str, bytes]) -> None:
    """Put the payloads into the connected Ray cluster's key-value store (overwriting: the same key is the same
    spec)."""
    from ray.experimental import internal_kv

    for key, payload in payloads.items():
        internal_kv._internal_kv_put(key, payload, overwrite=True, namespace=_NAMESPACE)


def fetch(key: str) -> dict[str, Any]:
    """A trial's payload from the cluster's key-value store (the trial runs in a Ray worker)."""
    from ray.experimental import internal_kv

    payload: bytes | None = internal_kv._internal_kv_get(key, namespace=_NAMESPACE)
    if payload is None:
        raise RuntimeError(
            f"MoE-GUIDE: the driver published no payload {key!r} in this Ray cluster (a trial started by "
            "another driver, or a cluster restarted since?): resume the sweep with the CLI, which publishes it"
        )
    return pickle.loads(payload)


def apply_payload(config, payload: dict[str, Any]) -> None:
    """Give ``config`` (a built, not yet validated MoEGuideConfig) its prepared model and demonstrations."""
    from rllib_moeguide.demos import Demonstrations

    if payload.get("similarity") is not None:
        config._similarity_state = payload["similarity"]
    if payload.get("demos") is not None:
        d = payload["demos"]
        config._given_demos = Demonstrations(
            d["states"],
            d["episode_lengths"],
            source=d["source"],
            unobserved=d.get("unobserved", ()),
            frame_spacing=d.get("frame_spacing", 1),
        )
