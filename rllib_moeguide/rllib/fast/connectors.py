"""RLlib's default EnvRunner connector pipelines, each run as one function (``fast_path(sampler="lean")``).

An EnvRunner step of SAC on one env passes its observation through RLlib's default
env-to-module pipeline (five connector pieces) and the module's output through the default
module-to-env pipeline (six pieces): ~0.6 ms per env step on these CPUs, a third of
``EnvRunner.sample()`` (bench/RESULTS.md, "throughput (lean sampler, in one process)": 1.62
vs 2.00 ms with these classes), most of it generic machinery --
``tree.map_structure`` over per-episode dicts, a timer per piece, deep copies -- around a
few array operations. :class:`LeanEnvToModulePipeline` and :class:`LeanModuleToEnvPipeline`
are those pipelines (same pieces, same state, same checkpoints) whose ``__call__`` does the
pieces' work directly when it is the work of the default pieces:

* env-to-module: each episode's latest observation (``AddObservationsFromEpisodesToBatch``),
  batched with RLlib's ``batch`` (``BatchIndividualItems``, which also leaves the
  ``memorized_map_structure`` the module-to-env side reads) and converted with
  ``convert_to_torch_tensor`` (``NumpyToTensor``, its ``device`` and ``pin_memory``); the
  time-rank and state pieces do nothing for a stateless module;
* module-to-env: the module's action distribution (exploration or inference class, made
  deterministic when not exploring), ``sample()`` and ``logp()`` of the sample
  (``GetActions``, the same calls, so torch's generator is drawn from exactly as there),
  ``convert_to_numpy`` (``TensorToNumpy``), one item per env (``UnBatchToIndividualItems``),
  ``unsquash_action`` or ``clip_action`` on a copy of each action (``NormalizeAndClipActions``,
  its flags and action-space struct), and lists per column with the actions batched for the
  vector env (``ListifyDataForVectorEnv``). For a single ``Box`` action space on CPU these
  per-item steps run on whole arrays (:func:`_box_batch`: elementwise, so the same values and
  dtypes; ~0.1 ms less per env step on Hopper).

They take this path only for single-agent episodes, a stateless module, an empty input batch
(env-to-module) or a forward output holding only ``action_dist_inputs`` (module-to-env);
anything else -- and any pipeline that is not exactly RLlib's default (custom connector
pieces, multi-agent) -- runs RLlib's pieces as before (:func:`lean_pipeline` returns such a
pipeline unchanged). Each pipeline call is still timed as a whole under RLlib's
``connector_pipeline_timer`` key; the per-piece timers are not logged.

``tests/rllib/test_lean_sampler.py`` runs both pipelines on the same episodes and generator
state (equal outputs, array for array) and trains an algorithm with each sampler (equal
episodes).
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.connectors.common import (
    AddObservationsFromEpisodesToBatch,
    AddStatesFromEpisodesToBatch,
    AddTimeDimToBatchAndZeroPad,
    BatchIndividualItems,
    NumpyToTensor,
    TensorToNumpy,
)
from ray.rllib.connectors.env_to_module import EnvToModulePipeline
from ray.rllib.connectors.module_to_env import (
    GetActions,
    ListifyDataForVectorEnv,
    ModuleToEnvPipeline,
    NormalizeAndClipActions,
    RemoveSingleTsTimeRankFromBatch,
    UnBatchToIndividualItems,
)
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.metrics import CONNECTOR_PIPELINE_TIMER
from ray.rllib.utils.numpy import convert_to_numpy
from ray.rllib.utils.spaces.space_utils import batch as batch_fn
from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action
from ray.rllib.utils.spaces.space_utils import unbatch as unbatch_fn
from ray.rllib.utils.torch_utils import convert_to_torch_tensor

__all__ = [
    "LeanEnvToModulePipeline",
    "LeanModuleToEnvPipeline",
    "lean_pipeline",
    "ENV_TO_MODULE_PIECES",
    "MODULE_TO_ENV_PIECES",
]

#: RLlib 2.61's default single-agent pipelines, piece by piece (``AlgorithmConfig.build_*_connector``).
ENV_TO_MODULE_PIECES = (
    AddObservationsFromEpisodesToBatch,
    AddTimeDimToBatchAndZeroPad,
    AddStatesFromEpisodesToBatch,
    BatchIndividualItems,
    NumpyToTensor,
)
MODULE_TO_ENV_PIECES = (
    GetActions,
    TensorToNumpy,
    UnBatchToIndividualItems,
    RemoveSingleTsTimeRankFromBatch,
    NormalizeAndClipActions,
    ListifyDataForVectorEnv,
)


def _single_agent(episodes) -> bool:
    return bool(episodes) and all(type(episode) is SingleAgentEpisode for episode in episodes)


def _timed(metrics, kwargs):
    """RLlib's whole-pipeline timer (or None without a metrics logger)."""
    if not metrics:
        return None
    stats = metrics.log_time(kwargs.get("metrics_prefix_key", ()) + (CONNECTOR_PIPELINE_TIMER,))
    stats.__enter__()
    return stats


class LeanEnvToModulePipeline(EnvToModulePipeline):
    """RLlib's default env-to-module pipeline, run as one function where it can be (module docstring)."""

    def __call__(
        self,
        *,
        rl_module,
        batch: dict | None = None,
        episodes,
        explore=None,
        shared_data=None,
        metrics=None,
        **kwargs,
    ) -> Any:
        if batch or rl_module is None or rl_module.is_stateful() or not _single_agent(episodes):
            return super().__call__(
                rl_module=rl_module,
                batch=batch if batch is not None else {},
                episodes=episodes,
                explore=explore,
                shared_data=shared_data,
                metrics=metrics,
                **kwargs,
            )
        timer = _timed(metrics, kwargs)
        to_tensor = self.connectors[-1]
        observations = batch_fn(
            [episode.get_observations(-1) for episode in episodes], individual_items_already_have_batch_dim="auto"
        )
        if shared_data is not None:
            shared_data["memorized_map_structure"] = [episode.id_ for episode in episodes]
        out = {
            Columns.OBS: convert_to_torch_tensor(
                observations, pin_memory=to_tensor._pin_memory, device=to_tensor._device
            )
        }
        if timer is not None:
            timer.__exit__(None, None, None)
        return out


class LeanModuleToEnvPipeline(ModuleToEnvPipeline):
    """RLlib's default module-to-env pipeline, run as one function where it can be (module docstring)."""

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, metrics=None, **kwargs) -> Any:
        if (
            rl_module is None
            or rl_module.is_stateful()
            or not _single_agent(episodes)
            or set(batch) != {Columns.ACTION_DIST_INPUTS}
            or (shared_data or {}).get("_added_single_ts_time_rank")
        ):
            return super().__call__(
                rl_module=rl_module,
                batch=batch,
                episodes=episodes,
                explore=explore,
                shared_data=shared_data,
                metrics=metrics,
                **kwargs,
            )
        timer = _timed(metrics, kwargs)
        # GetActions
        dist_class = (
            rl_module.get_exploration_action_dist_cls() if explore else rl_module.get_inference_action_dist_cls()
        )
        dist = dist_class.from_logits(batch[Columns.ACTION_DIST_INPUTS])
        if not explore:
            dist = dist.to_deterministic()
        actions = dist.sample()
        batch = {
            Columns.ACTION_DIST_INPUTS: batch[Columns.ACTION_DIST_INPUTS],
            Columns.ACTIONS: actions,
            Columns.ACTION_LOGP: dist.logp(actions),
        }
        normalize = self.connectors[4]
        if isinstance(normalize._action_space_struct, gym.spaces.Box) and all(
            t.device.type == "cpu" for t in batch.values()
        ):
            out = _box_batch(batch, normalize)
            if timer is not None:
                timer.__exit__(None, None, None)
            return out
        # TensorToNumpy, UnBatchToIndividualItems (one item per env, in the episodes' order)
        batch = {column: unbatch_fn(data) for column, data in convert_to_numpy(batch).items()}
        # NormalizeAndClipActions: on a copy, the sampled actions stay as they are
        if normalize.normalize_actions or normalize.clip_actions:
            adjust = unsquash_action if normalize.normalize_actions else clip_action
            batch[Columns.ACTIONS_FOR_ENV] = [
                adjust(copy.deepcopy(action), normalize._action_space_struct) for action in batch[Columns.ACTIONS]
            ]
        # ListifyDataForVectorEnv: lists per column, the actions batched for the vector env
        for column in (Columns.ACTIONS_FOR_ENV, Columns.ACTIONS):
            if column in batch:
                batch[column] = batch_fn(batch[column])
        if timer is not None:
            timer.__exit__(None, None, None)
        return batch


def _numpy(tensor) -> np.ndarray:
    """``convert_to_numpy`` of one CPU tensor with a batch dim: a float32 / int32 copy, like ``reduce_type=True``."""
    array = tensor.detach().numpy()
    if np.issubdtype(array.dtype, np.floating):
        return array.astype(np.float32)
    if np.issubdtype(array.dtype, int):
        return array.astype(np.int32)
    return array.copy()


def _box_batch(batch: dict, normalize) -> dict:
    """The module-to-env pieces' output for one ``Box`` action space, on whole arrays (the same values and dtypes).

    Per-item work on a Box is elementwise, so one array operation gives each env's item:
    ``unsquash_action`` / ``clip_action`` of the batch equal the stacked per-item results, and
    the per-env lists are the rows of the converted arrays (what ``unbatch`` makes).
    """
    arrays = {column: _numpy(tensor) for column, tensor in batch.items()}
    out = {column: array if column == Columns.ACTIONS else list(array) for column, array in arrays.items()}
    if normalize.normalize_actions or normalize.clip_actions:
        adjust = unsquash_action if normalize.normalize_actions else clip_action
        out[Columns.ACTIONS_FOR_ENV] = np.asarray(adjust(arrays[Columns.ACTIONS], normalize._action_space_struct))
    return out


def lean_pipeline(pipeline):
    """``pipeline`` as its lean class if it is exactly RLlib's default single-agent pipeline, else ``pipeline``
    itself."""
    for pieces, lean in (
        (ENV_TO_MODULE_PIECES, LeanEnvToModulePipeline),
        (MODULE_TO_ENV_PIECES, LeanModuleToEnvPipeline),
    ):
        if isinstance(pipeline, lean.__bases__[0]) and tuple(type(piece) for piece in pipeline.connectors) == pieces:
            return lean(
                input_observation_space=pipeline.input_observation_space,
                input_action_space=pipeline.input_action_space,
                connectors=list(pipeline.connectors),
            )
    return pipeline
