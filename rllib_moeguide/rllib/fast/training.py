"""The fast replay path's training step: sample, store flat, update from index batches.

One call of a :class:`FastTrainingStep` (what ``MoEGuide.training_step`` runs when
``fast_path(replay="flat")``, the default; the object owns the state the steps share):

1. ``EnvRunner.sample()`` on every EnvRunner (RLlib's ``synchronous_parallel_sample``;
   ``rollout_fragment_length`` env steps per env copy), metrics aggregated as usual;
2. the episodes go into the :class:`~rllib_moeguide.rllib.replay.flat.FlatReplayBuffer`
   (R_sim computed there, once);
3. ``replay_ratio x (env steps just added)`` gradient updates (a fractional remainder
   carries over to the next step), each on a batch gathered by index and handed to
   ``LearnerGroup.update(batch=MultiAgentBatch)`` -- RLlib's learner connector, built for
   episodes, is not needed for a ready batch and is skipped by RLlib itself;
4. priorities from the updates' TD errors (prioritized buffer), then one weight sync.

Details that keep it equal to RLlib's own loop:

* ``timesteps`` passed to the k-th of n updates is interpolated between the env-step
  count before and after this step's sample, so ``target_network_update_freq > 0``
  still sees distinct timesteps (with one shared value, only the first of the n
  updates would update the target);
* learning starts once ``num_steps_sampled_before_learning_starts`` env steps were
  sampled **and** the buffer holds them -- after a restore without buffer state the
  step counter is already past the threshold while the buffer is empty, so the buffer
  refills to the threshold first;
* with a local Learner, updates skip the metrics reduce (``_no_metrics_reduce``): this
  package's learner hands each update's TD errors over directly (priorities are set
  after every update, as in RLlib's loop), keeps only the last update's loss stats
  (RLlib logs them with window 1: the last value is what is reported), and its metrics
  are reduced once per training iteration, in the step RLlib's loop stops after
  (:meth:`FastTrainingStep.flush`; ~3 ms saved per update); with
  RLlib's learner, all but the last update of a step skip it and the step's TD errors
  come from the reduced results. Remote Learners reduce every update;
* likewise a lone local EnvRunner's metrics (``get_metrics()``, ~1-1.5 ms per call) are
  fetched once per iteration (:meth:`FastTrainingStep.flush`); meanwhile the env steps
  sampled are counted here, so learning start, ``timesteps`` and the iteration's stop
  test see the same numbers as with a fetch per step. Remote EnvRunners report with
  every sample, as in RLlib.

Weight sync: with no remote EnvRunners and a local Learner, the Learner's module and
the local EnvRunner's module live in this process; their tensors are copied in one
``torch._foreach_copy_`` instead of RLlib's ``sync_weights`` (a ``get_state`` round trip
through numpy, ~4-7 ms per call here). Otherwise RLlib's ``sync_weights`` runs.
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
import torch
from ray.rllib.core import DEFAULT_AGENT_ID, DEFAULT_MODULE_ID
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_AGENT_STEPS_SAMPLED_LIFETIME,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    REPLAY_BUFFER_ADD_DATA_TIMER,
    REPLAY_BUFFER_RESULTS,
    REPLAY_BUFFER_SAMPLE_TIMER,
    REPLAY_BUFFER_UPDATE_PRIOS_TIMER,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TD_ERROR_KEY,
    TIMERS,
)
from ray.rllib.utils.numpy import convert_to_numpy

__all__ = ["FastTrainingStep", "IterationClock", "LocalWeightSync"]


class IterationClock:
    """When RLlib's loop may end the current training iteration (``TrainIterCtx.should_stop``).

    RLlib compiles the iteration's results right after its last training step, so metrics
    that are deferred within an iteration must be in by then. :meth:`may_end` is asked after
    every step; the time test is taken one step early (two step durations of margin): an
    early flush costs one reduce, a missed one would move this iteration's metrics into the
    next result.
    """

    def __init__(self, algo) -> None:
        self.algo = algo
        self._start_time, self._start_sampled = 0.0, 0
        self._last_step = time.time()

    def start(self) -> None:
        """A training iteration starts (what ``TrainIterCtx`` measures from)."""
        self._start_time = self._last_step = time.time()
        self._start_sampled = self.algo.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)

    def may_end(self, pending_env_steps: int = 0) -> bool:
        """Whether the loop may stop after the step just taken (call once per step: it also times them).

        Args:
            pending_env_steps: Env steps sampled but not yet in the algorithm's metrics.
        """
        config = self.algo.config
        if config.min_train_timesteps_per_iteration:  # "trained" is only visible after a reduce
            return True
        now = time.time()
        step, self._last_step = now - self._last_step, now
        sampled = self.algo.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        sampled += pending_env_steps - self._start_sampled
        min_t, min_sample = config.min_time_s_per_iteration, config.min_sample_timesteps_per_iteration
        return (not min_t or now + 2 * step - self._start_time >= min_t) and (not min_sample or sampled >= min_sample)


class FastTrainingStep:
    """The fast path's training step for one algorithm (whose buffer is a ``FlatReplayBuffer``).

    Owns what the steps of an iteration share: env steps sampled but not yet in the
    metrics, the fractional update credit (checkpointed by the algorithm), whether Learner
    metrics wait for a reduce, and the local weight sync.
    """

    def __init__(self, algo, clock: IterationClock) -> None:
        self.algo = algo
        self.clock = clock
        #: Gradient updates owed (fractional with replay_ratio != 1); carried between steps.
        self.update_credit = 0.0
        self._env_steps_pending = 0
        self._learner_metrics_pending = False
        self._weight_sync: LocalWeightSync | None = None

    def __call__(self) -> bool:
        """One training step; returns whether RLlib's loop may end the iteration after it (then all is flushed)."""
        self._sample_store_update()
        may_end = self.clock.may_end(self._env_steps_pending)
        if may_end:
            self.flush()
        return may_end

    def flush(self) -> None:
        """The deferred EnvRunner, replay-buffer and Learner metrics into the algorithm's results."""
        self._flush_env_runner_metrics()
        self._flush_learner_metrics()

    # ------------------------------------------------------------------ the step
    def _local_env_runner(self):
        """The local EnvRunner if it is the only one (its metrics can wait for the iteration's end), else None."""
        group = self.algo.env_runner_group
        if group.num_remote_env_runners() > 0 or group.local_env_runner is None:
            return None
        return group.local_env_runner

    def _sample_store_update(self) -> None:
        """One round of the loop: sample, store (R_sim is scored as transitions enter), update as the ratio allows."""
        added = self._sample_and_store()
        due = self._updates_due(added)
        if due is not None:
            learner = self.algo.learner_group._learner if self.algo.learner_group.is_local else None
            # A local MoEGuideSACTorchLearner hands over each update's TD errors directly, so its
            # metrics are reduced once per training iteration (flush), not per update.
            if learner is not None and hasattr(learner, "last_td_errors"):
                self._deferred_updates(learner, *due)
            else:
                self._reduced_updates(learner, *due)
            with self.algo.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
                self._sync_weights(learner)

    def _sample_and_store(self) -> int:
        """Sample from the EnvRunners and add the episodes to the buffer; returns the transitions added."""
        algo = self.algo
        metrics = algo.metrics
        runner = self._local_env_runner()
        with metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            if runner is not None:
                # What synchronous_parallel_sample does for a local EnvRunner, minus get_metrics():
                # its metrics are fetched once per iteration (flush), the env steps counted here meanwhile.
                episodes, steps = [], 0
                while steps == 0:
                    episodes = runner.sample()
                    steps = sum(len(episode) for episode in episodes)
                self._env_steps_pending += steps
            else:
                episodes, env_runner_results = synchronous_parallel_sample(
                    worker_set=algo.env_runner_group,
                    concat=True,
                    sample_timeout_s=algo.config.sample_timeout_s,
                    _uses_new_env_runners=True,
                    _return_metrics=True,
                )
                metrics.aggregate(env_runner_results, key=ENV_RUNNER_RESULTS)
        with metrics.log_time((TIMERS, REPLAY_BUFFER_ADD_DATA_TIMER)):
            buffer = algo.local_replay_buffer
            before = buffer.num_added
            buffer.add(episodes)
            return buffer.num_added - before

    def _updates_due(self, added: int):
        """``(num_updates, added, current_ts, agent_ts)`` for the updates ``added`` transitions earn, or None."""
        config, metrics, buffer = self.algo.config, self.algo.metrics, self.algo.local_replay_buffer
        pending = self._env_steps_pending
        current_ts = int(metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)) + pending
        start = config.num_steps_sampled_before_learning_starts
        if current_ts < start or len(buffer) < max(1, min(start, buffer.capacity)):
            return None
        self.update_credit += added * config.replay_ratio
        num_updates = int(self.update_credit)
        self.update_credit -= num_updates
        if num_updates == 0:
            return None
        agent_ts = dict(metrics.peek((ENV_RUNNER_RESULTS, NUM_AGENT_STEPS_SAMPLED_LIFETIME), default={}))
        if pending:  # single-agent: agent steps are env steps
            agent_ts = (
                {agent: count + pending for agent, count in agent_ts.items()}
                if agent_ts
                else {DEFAULT_AGENT_ID: current_ts}
            )
        return num_updates, added, current_ts, agent_ts

    def _update(
        self, learner, k: int, num_updates: int, added: int, current_ts: int, agent_ts: dict, skip_reduce: bool
    ):
        """Update ``k`` of ``num_updates``: sample a batch, one learner update; returns (results, sampled indices)."""
        metrics, buffer = self.algo.metrics, self.algo.local_replay_buffer
        batch_size = self.algo.config.total_train_batch_size
        with metrics.log_time((TIMERS, REPLAY_BUFFER_SAMPLE_TIMER)):
            batch = buffer.sample(batch_size)
            indices = buffer.last_sampled
        timestep = current_ts - added + round((k + 1) * added / num_updates)
        with metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            update = dict(
                batch=MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(batch)}, env_steps=batch_size),
                timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: timestep, NUM_AGENT_STEPS_SAMPLED_LIFETIME: agent_ts},
                **({"_no_metrics_reduce": True} if skip_reduce else {}),
            )
            # A local Learner is called directly: LearnerGroup.update would only wrap the batch in a TrainingData
            # (validated and resolved twice) and time the call for Ray's Prometheus metrics -- the same update and
            # result, ~0.5-1 ms less per env step (bench/RESULTS.md, the EnvRunner's per-part breakdown).
            out = [learner.update(**update)] if learner is not None else self.algo.learner_group.update(**update)
        return out, indices

    def _deferred_updates(self, learner, num_updates: int, added: int, current_ts: int, agent_ts: dict) -> None:
        """The fast learner's updates: metrics reduced once per iteration; priorities set after each update."""
        metrics, buffer = self.algo.metrics, self.algo.local_replay_buffer
        learner.defer_loss_stats = True
        for k in range(num_updates):
            _, indices = self._update(learner, k, num_updates, added, current_ts, agent_ts, skip_reduce=True)
            self._learner_metrics_pending = True
            if buffer.prioritized:
                with metrics.log_time((TIMERS, REPLAY_BUFFER_UPDATE_PRIOS_TIMER)):
                    buffer.update_priorities(convert_to_numpy(learner.last_td_errors[DEFAULT_MODULE_ID]), indices)

    def _reduced_updates(self, learner, num_updates: int, added: int, current_ts: int, agent_ts: dict) -> None:
        """Any other learner's updates: results reduced after the last; priorities set then, in sampling order."""
        metrics, buffer = self.algo.metrics, self.algo.local_replay_buffer
        results, sampled = [], []
        for k in range(num_updates):
            skip_reduce = learner is not None and k < num_updates - 1
            out, indices = self._update(learner, k, num_updates, added, current_ts, agent_ts, skip_reduce=skip_reduce)
            if out and out[0] is not None:
                results.extend(out)
            sampled.append(indices)
        td_errors = _pop_td_errors(results)
        metrics.aggregate(results, key=LEARNER_RESULTS)
        if buffer.prioritized and td_errors.get(DEFAULT_MODULE_ID):
            with metrics.log_time((TIMERS, REPLAY_BUFFER_UPDATE_PRIOS_TIMER)):
                errors = np.concatenate(td_errors[DEFAULT_MODULE_ID])
                indices = np.concatenate(sampled)
                if len(errors) != len(indices):
                    raise RuntimeError(
                        f"fast replay: {len(errors)} TD errors came back for {len(indices)} sampled transitions"
                    )
                # These updates were drawn before any of their priorities changed; set in order.
                for chunk_idx, chunk_err in zip(np.split(indices, num_updates), np.split(errors, num_updates)):
                    buffer.update_priorities(chunk_err, chunk_idx)

    def _sync_weights(self, learner) -> None:
        group = self.algo.env_runner_group
        if learner is not None and group.num_remote_env_runners() == 0 and group.local_env_runner is not None:
            if self._weight_sync is None or not self._weight_sync.valid_for(self.algo):
                self._weight_sync = LocalWeightSync(self.algo)
            self._weight_sync()
        else:
            group.sync_weights(
                from_worker_or_learner_group=self.algo.learner_group,
                policies={DEFAULT_MODULE_ID},
                global_vars=None,
                inference_only=True,
            )

    # ------------------------------------------------------------------ deferred metrics
    def _flush_env_runner_metrics(self) -> None:
        algo = self.algo
        for name, value in algo.local_replay_buffer.get_metrics().items():
            algo.metrics.log_value((REPLAY_BUFFER_RESULTS, name), value, reduce="item")
        if not self._env_steps_pending:
            return
        self._env_steps_pending = 0
        runner = self._local_env_runner()
        if runner is not None:
            algo.metrics.aggregate([runner.get_metrics()], key=ENV_RUNNER_RESULTS)

    def _flush_learner_metrics(self) -> None:
        if not self._learner_metrics_pending:
            return
        self._learner_metrics_pending = False
        learner = self.algo.learner_group._learner
        if hasattr(learner, "log_deferred_loss_stats"):
            learner.log_deferred_loss_stats()
        results = [learner.metrics.reduce()]
        _pop_td_errors(results)
        self.algo.metrics.aggregate(results, key=LEARNER_RESULTS)


def _pop_td_errors(results: list) -> dict:
    """TD errors out of Learner results (they are not for logging), per module."""
    td_errors = defaultdict(list)
    for res in results:
        for module_id, module_results in res.items():
            if TD_ERROR_KEY in module_results:
                td_errors[module_id].append(
                    np.asarray(convert_to_numpy(module_results.pop(TD_ERROR_KEY).peek())).reshape(-1)
                )
    return td_errors


class LocalWeightSync:
    """Copies the local Learner's module weights into the local EnvRunner's module (same process)."""

    def __init__(self, algo) -> None:
        self._learner_module = algo.learner_group._learner.module[DEFAULT_MODULE_ID]
        self._runner_module = _single_module(algo.env_runner_group.local_env_runner.module)
        source = self._learner_module.state_dict(keep_vars=True)
        self.dst, self.src = [], []
        for name, tensor in self._runner_module.state_dict(keep_vars=True).items():
            if name not in source:
                raise KeyError(f"weight sync: the EnvRunner's module has {name!r}, the Learner's does not")
            if source[name].shape != tensor.shape:
                raise ValueError(
                    f"weight sync: {name!r} has shape {tuple(tensor.shape)} on the EnvRunner, "
                    f"{tuple(source[name].shape)} on the Learner"
                )
            self.dst.append(tensor.data)
            self.src.append(source[name].data)

    def valid_for(self, algo) -> bool:
        return self._learner_module is algo.learner_group._learner.module[
            DEFAULT_MODULE_ID
        ] and self._runner_module is _single_module(algo.env_runner_group.local_env_runner.module)

    def __call__(self) -> None:
        with torch.no_grad():
            torch._foreach_copy_(self.dst, self.src)


def _single_module(module):
    # The EnvRunner holds the RLModule itself; a MultiRLModule holds it under the default id.
    try:
        return module[DEFAULT_MODULE_ID]
    except (TypeError, KeyError):
        return module
