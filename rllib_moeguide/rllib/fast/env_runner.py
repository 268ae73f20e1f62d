"""A ``SingleAgentEnvRunner`` whose ``sample()`` logs its metrics once per ``get_metrics()``
(``fast_path(env_runner="lean")``).

RLlib's ``SingleAgentEnvRunner.sample`` makes ~12 ``MetricsLogger`` calls per call (time
between samples, weights seq no, the sample timer, the module's inference timer per env
step, eight step and episode counters) and a Prometheus counter increment, and calls every
episode callback hook per env step whether anything listens or not. On the fast path
(:mod:`rllib_moeguide.rllib.fast.training`) ``sample()`` runs once per env step, so that is
paid per env step (measured: ``sample()`` at ~1.6 ms per env step against 0.08 ms
for the raw ``env.step``).

:class:`LeanSingleAgentEnvRunner` steps the vector env and builds RLlib's own
``SingleAgentEpisode`` chunks exactly as RLlib does (the same calls, in the same order: the
same episodes, random draws and replay contents), and changes only the bookkeeping:

* **metrics are buffered** (:class:`~rllib_moeguide.rllib.fast.deferred_metrics.DeferredMetrics`) and handed to
  the ``MetricsLogger``
  in :meth:`get_metrics`, just before RLlib's reduce: counters (``reduce="sum"`` /
  ``"lifetime_sum"``) as one summed value, ``window=1`` values as their last value, timers
  (EMA) every value in order -- so the reduced results are the ones RLlib reports (same
  keys; the counters, episode returns and lengths equal; timers are wall-clock);
* the Prometheus ``num_env_steps_sampled`` counter is incremented once per
  ``get_metrics()`` with the steps since the last one;
* episode callback hooks (``on_episode_created/start/step/end``, ``on_sample_end``) are
  called only if a callbacks class overrides them or a callable is configured for them
  (decided once, at construction);
* this package's lean connector pipelines are timed here (buffered) instead of by a
  ``log_time`` per call; RLlib's own pipelines time themselves as before.

Measured (bench/RESULTS.md, "throughput: lean EnvRunner and one-batch update, in one
process"): 1.012x the env steps/s of RLlib's runner on the Hopper fast path -- the step is
dominated by the SAC update, and the episode bookkeeping itself (``add_env_step``, ``cut``,
``to_numpy``) is RLlib's and stays.

RLlib's own ``sample()`` runs instead (after flushing what is buffered, so the order of
values is kept) when sampling whole episodes (``num_episodes=...`` or
``batch_mode="complete_episodes"``), with ``random_actions=True``, with an
``EnvRunnerState`` server, or without an RLModule. Anything that reads the runner's
``metrics`` directly (not through ``get_metrics()``) between two ``get_metrics()`` calls
sees the buffered values missing: call :meth:`flush_metrics` first.

``tests/rllib/test_lean_env_runner.py`` runs RLlib's runner and this one side by side from
the same seed (episodes, replay contents, weights after training, reported metrics,
checkpoints across the two).
"""

from __future__ import annotations

import time
from typing import Any

from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.callbacks.utils import make_callback
from ray.rllib.core import DEFAULT_AGENT_ID, DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.env.env_runner import ENV_STEP_FAILURE
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.utils.metrics import (
    CONNECTOR_PIPELINE_TIMER,
    ENV_TO_MODULE_CONNECTOR,
    MODULE_TO_ENV_CONNECTOR,
    NUM_AGENT_STEPS_SAMPLED,
    NUM_AGENT_STEPS_SAMPLED_LIFETIME,
    NUM_ENV_STEPS_SAMPLED,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_EPISODES,
    NUM_EPISODES_LIFETIME,
    NUM_MODULE_STEPS_SAMPLED,
    NUM_MODULE_STEPS_SAMPLED_LIFETIME,
    RLMODULE_INFERENCE_TIMER,
    SAMPLE_TIMER,
    TIME_BETWEEN_SAMPLING,
    WEIGHTS_SEQ_NO,
)
from ray.rllib.utils.spaces.space_utils import unbatch

from rllib_moeguide.rllib.fast.connectors import LeanEnvToModulePipeline, LeanModuleToEnvPipeline
from rllib_moeguide.rllib.fast.deferred_metrics import DeferredMetrics
from rllib_moeguide.rllib.quiet import quiet_mujoco, quiet_requested

LEAN_PIPELINES = (LeanEnvToModulePipeline, LeanModuleToEnvPipeline)

__all__ = ["LeanSingleAgentEnvRunner", "EPISODE_HOOKS"]

#: The per-episode callback hooks an EnvRunner makes (RLlibCallback method = config attribute ``callbacks_<name>``).
EPISODE_HOOKS = ("on_episode_created", "on_episode_start", "on_episode_step", "on_episode_end", "on_sample_end")


def _hooks_in_use(runner) -> dict[str, bool]:
    """Which episode hooks anything listens to: an overriding callbacks class or a configured callable."""
    used = {}
    for name in EPISODE_HOOKS:
        base = getattr(RLlibCallback, name)
        by_class = any(getattr(type(cb), name, base) is not base for cb in runner._callbacks)
        functions = getattr(runner.config, f"callbacks_{name}", None)
        used[name] = by_class or bool(functions)
    return used


class LeanSingleAgentEnvRunner(SingleAgentEnvRunner):
    """RLlib's ``SingleAgentEnvRunner`` with its per-call metrics buffered until ``get_metrics()`` (same episodes)."""

    def __init__(self, *, config, **kwargs) -> None:
        if quiet_requested():  # a sweep's remote runner, in its own process: MuJoCo's warnings as the trial has them
            quiet_mujoco()
        super().__init__(config=config, **kwargs)
        self._deferred = DeferredMetrics()
        self._unreported_env_steps = 0
        self._hooks = _hooks_in_use(self)

    # ------------------------------------------------------------------ metrics
    def flush_metrics(self) -> None:
        """Hand the buffered metrics to ``self.metrics`` (``get_metrics()`` does this itself)."""
        if self._deferred:
            self._deferred.flush_into(self.metrics)
        if self._unreported_env_steps:
            self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=self._unreported_env_steps)
            self._unreported_env_steps = 0

    def get_metrics(self):
        self.flush_metrics()
        return super().get_metrics()

    def _increase_sampled_metrics(self, num_steps, num_episodes_completed):
        # RLlib's counters, as RLlib logs them (sum / lifetime_sum), summed until get_metrics().
        add = self._deferred.add
        add(NUM_ENV_STEPS_SAMPLED, num_steps, reduce="sum")
        add((NUM_AGENT_STEPS_SAMPLED, DEFAULT_AGENT_ID), num_steps, reduce="sum")
        add((NUM_MODULE_STEPS_SAMPLED, DEFAULT_MODULE_ID), num_steps, reduce="sum")
        add(NUM_EPISODES, num_episodes_completed, reduce="sum")
        add(NUM_ENV_STEPS_SAMPLED_LIFETIME, num_steps, reduce="lifetime_sum", with_throughput=True)
        add((NUM_AGENT_STEPS_SAMPLED_LIFETIME, DEFAULT_AGENT_ID), num_steps, reduce="lifetime_sum")
        add((NUM_MODULE_STEPS_SAMPLED_LIFETIME, DEFAULT_MODULE_ID), num_steps, reduce="lifetime_sum")
        add(NUM_EPISODES_LIFETIME, num_episodes_completed, reduce="lifetime_sum")
        return num_steps

    def _make_on_episode_callback(self, which: str, idx: int, episodes) -> None:
        if self._hooks.get(which, True):
            super()._make_on_episode_callback(which, idx, episodes)

    # ------------------------------------------------------------------ sampling
    def _connector(self, pipeline, prefix: str, **kwargs):
        """Run a connector pipeline; this package's lean pipelines are timed here (buffered), RLlib's time
        themselves."""
        if not isinstance(pipeline, LEAN_PIPELINES):
            return pipeline(metrics=self.metrics, metrics_prefix_key=(prefix,), **kwargs)
        tick = time.perf_counter()
        out = pipeline(metrics=None, **kwargs)
        self._deferred.push((prefix, CONNECTOR_PIPELINE_TIMER), time.perf_counter() - tick)
        return out

    def sample(
        self,
        *,
        num_timesteps: int | None = None,
        num_episodes: int | None = None,
        explore: bool | None = None,
        random_actions: bool = False,
        force_reset: bool = False,
    ) -> list[Any]:
        """RLlib's ``sample()`` (same arguments and episodes); metrics buffered until :meth:`get_metrics`."""
        if self.env is None:
            raise ValueError(f"{self} doesn't have an env! Can't call `sample()` on it.")
        assert not (num_timesteps is not None and num_episodes is not None)
        if num_timesteps is None and num_episodes is None and self.config.batch_mode == "truncate_episodes":
            num_timesteps = self.config.get_rollout_fragment_length(self.worker_index) * self.num_envs
        if num_timesteps is None or random_actions or self._env_runner_state_server is not None or self.module is None:
            self.flush_metrics()  # RLlib's path logs directly: keep the order of values
            return super().sample(
                num_timesteps=num_timesteps,
                num_episodes=num_episodes,
                explore=explore,
                random_actions=random_actions,
                force_reset=force_reset,
            )
        assert num_timesteps >= 0
        deferred = self._deferred
        start = time.perf_counter()
        if self._time_after_sampling is not None:
            deferred.push(TIME_BETWEEN_SAMPLING, start - self._time_after_sampling)
        deferred.last(WEIGHTS_SEQ_NO, self._weights_seq_no, window=1)
        if explore is None:
            explore = self.config.explore
        samples = self._sample_timesteps(num_timesteps, explore, force_reset)
        if self._hooks["on_sample_end"]:
            make_callback(
                "on_sample_end",
                callbacks_objects=self._callbacks,
                callbacks_functions=self.config.callbacks_on_sample_end,
                kwargs=dict(env_runner=self, metrics_logger=self.metrics, samples=samples),
            )
        self._time_after_sampling = time.perf_counter()
        deferred.push(SAMPLE_TIMER, self._time_after_sampling - start)
        return samples

    def _sample_timesteps(self, num_timesteps: int, explore: bool, force_reset: bool) -> list[Any]:
        """RLlib's ``_sample(num_timesteps=...)``, step for step, with the inference timer buffered."""
        ts = 0
        done_episodes_to_return = []
        if force_reset or self._needs_initial_reset:
            self._reset_envs_and_episodes(explore)
        num_runners = self.config.num_env_runners or 1
        while ts < num_timesteps:
            to_env = self._act(explore, (self.num_env_steps_sampled_lifetime // num_runners + ts) * num_runners)
            actions = to_env.pop(Columns.ACTIONS)
            actions_for_env = to_env.pop(Columns.ACTIONS_FOR_ENV, actions)
            results = self._try_env_step(actions_for_env)
            if results == ENV_STEP_FAILURE:
                ts = 0
                self._reset_envs_and_episodes(explore)
                continue
            observations, rewards, terminateds, truncateds, infos = results
            observations, actions = unbatch(observations), unbatch(actions)
            steps, call_on_episode_start = self._add_to_episodes(
                to_env, observations, actions, rewards, terminateds, truncateds, infos
            )
            ts += steps
            self._cached_to_module = self._connector(
                self._env_to_module,
                ENV_TO_MODULE_CONNECTOR,
                episodes=self._ongoing_episodes,
                batch={},
                explore=explore,
                rl_module=self.module,
                shared_data=self._shared_data,
                **{
                    Columns.OBS: observations,
                    Columns.ACTIONS: actions,
                    Columns.REWARDS: rewards,
                    Columns.INFOS: infos,
                    Columns.TERMINATEDS: terminateds,
                    Columns.TRUNCATEDS: truncateds,
                },
            )
            done_episodes_to_return.extend(self._after_step(call_on_episode_start))

        self._done_episodes_for_metrics.extend(done_episodes_to_return)
        ongoing_episodes_to_return = self._cut_ongoing_episodes()
        self._unreported_env_steps += ts
        self._increase_sampled_metrics(ts, len(done_episodes_to_return))
        return done_episodes_to_return + ongoing_episodes_to_return

    def _act(self, explore: bool, global_env_steps_lifetime: int) -> dict:
        """The module's actions for the cached observations, through the module-to-env connector."""
        to_module = self._cached_to_module
        assert to_module is not None
        self._cached_to_module = None
        tick = time.perf_counter()
        if explore:
            to_env = self.module.forward_exploration(to_module, t=global_env_steps_lifetime)
        else:
            to_env = self.module.forward_inference(to_module)
        self._deferred.push(RLMODULE_INFERENCE_TIMER, time.perf_counter() - tick)
        return self._connector(
            self._module_to_env,
            MODULE_TO_ENV_CONNECTOR,
            rl_module=self.module,
            batch=to_env,
            episodes=self._ongoing_episodes,
            explore=explore,
            shared_data=self._shared_data,
        )

    def _add_to_episodes(self, to_env, observations, actions, rewards, terminateds, truncateds, infos):
        """Each env's reset or step into its ongoing episode: (env steps added, indices of episodes just reset)."""
        episodes = self._ongoing_episodes
        steps, call_on_episode_start = 0, set()
        for env_index in range(self.num_envs):
            extra_model_output = {k: v[env_index] for k, v in to_env.items()}
            extra_model_output[WEIGHTS_SEQ_NO] = self._weights_seq_no
            if not episodes[env_index].is_reset:
                episodes[env_index].add_env_reset(observation=observations[env_index], infos=infos[env_index])
                call_on_episode_start.add(env_index)
            else:
                steps += 1
                episodes[env_index].add_env_step(
                    observation=observations[env_index],
                    action=actions[env_index],
                    reward=rewards[env_index],
                    infos=infos[env_index],
                    terminated=terminateds[env_index],
                    truncated=truncateds[env_index],
                    extra_model_outputs=extra_model_output,
                )
        return steps, call_on_episode_start

    def _after_step(self, call_on_episode_start: set) -> list:
        """The episode callbacks someone listens to; the episodes that ended (replaced by new ones)."""
        episodes, hooks, done = self._ongoing_episodes, self._hooks, []
        for env_index in range(self.num_envs):
            if env_index in call_on_episode_start:
                if hooks["on_episode_start"]:
                    self._make_on_episode_callback("on_episode_start", env_index, episodes)
            elif hooks["on_episode_step"]:
                self._make_on_episode_callback("on_episode_step", env_index, episodes)
            if episodes[env_index].is_done:
                if hooks["on_episode_end"]:
                    self._make_on_episode_callback("on_episode_end", env_index, episodes)
                done.append(episodes[env_index].to_numpy() if self.episodes_to_numpy else episodes[env_index])
                self._new_episode(env_index, episodes)
        return done

    def _cut_ongoing_episodes(self) -> list:
        """RLlib's end of ``_sample``: the ongoing episodes' chunks to return, their continuations kept."""
        ongoing_episodes_to_return = []
        continuations = [
            eps.cut(len_lookback_buffer=self.config.episode_lookback_horizon) for eps in self._ongoing_episodes
        ]
        for eps in self._ongoing_episodes:
            if eps.t == 0:
                continue
            eps.validate()
            self._ongoing_episodes_for_metrics[eps.id_].append(eps)
            ongoing_episodes_to_return.append(eps.to_numpy() if self.episodes_to_numpy else eps)
        self._ongoing_episodes = continuations
        return ongoing_episodes_to_return
