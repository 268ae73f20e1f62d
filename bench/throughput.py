"""Env steps/s of SAC on Hopper-v5: stock RLlib, this package's fast path, a bare torch loop.

    python bench/throughput.py [--rounds 3] [--steps 400] [--stock-steps 100] [--no-write] [--note TEXT]

Same hyperparameters everywhere: batch 256, 2 x 256 ReLU actor and twin critics on
concat(obs, action), Adam lr 3e-4, tau 0.005, gamma 0.99, automatic entropy, one
gradient update per env step, learning from step 256, one env, no remote workers.

* ``bare torch SAC``: a CleanRL-style loop written here (numpy ring buffer, uniform
  replay; the reference the fast path is measured against);
* ``stock RLlib SAC``: ``SACConfig`` (episode replay, prioritized, learner connector);
* ``fast path`` variants: ``MoEGuideConfig`` with method ``er`` (plain SAC) and
  ``moe_guide`` (similarity model on shipped Hopper demos; also with thresholds that make
  R_sim = 0 everywhere, which repeats er's trajectory and so isolates guidance's cost), prioritized as RLlib's
  default, plus ``er`` with uniform replay (like the bare loop), ``er`` with RLlib's
  stock learner (what the learner changes give), and ``er`` sampling 4 env steps per
  training step (4 updates, one weight sync; ``rollout_fragment_length=4``), and ``er`` with
  ``fast_path(compile=True)`` (the update as one torch.compile-d function), prioritized and uniform.

The other modes are scripts of their own that use this one's variants and measurements:
``bench/throughput_guided.py`` (er against moe_guide only), ``bench/throughput_learners.py`` (the bare loop and
the fast path eager / compiled x prioritized / uniform, with the per-part breakdown), ``bench/throughput_sampler.py``
(the lean pipelines against RLlib's inside one process) and ``bench/throughput_vs_sb3.py`` (the bare loop,
Stable-Baselines3 and the fast path side by side; the lean EnvRunner A/B).

Each measurement is a fresh process (build, warm-up past learning start, then the timed
steps); the rounds interleave the variants (order reversed every other round) so drift
of this shared machine hits all alike; the median over rounds is reported. Goals (fast-path issue):
fast path (er) / bare >= 0.8, fast path moe_guide (R_sim = 0) / er >= 0.97.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, run_child, write_section  # noqa: E402

GOAL_BARE, GOAL_GUIDED = 0.8, 0.97
ZERO = "fast path, moe_guide, R_sim = 0"
ENV = "Hopper-v5"
LEARNING_STARTS = 256


class BareSAC:
    """A bare, CleanRL-style torch SAC on one env (the reference loop)."""

    def __init__(self, seed: int = 0) -> None:
        import gymnasium as gym
        import torch
        from torch import nn

        self.torch = torch
        self.env = gym.make(ENV)
        obs_dim, act_dim = self.env.observation_space.shape[0], self.env.action_space.shape[0]
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)

        def mlp(inp, out):
            return nn.Sequential(nn.Linear(inp, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, out))

        self.actor = mlp(obs_dim, 2 * act_dim)
        self.q1, self.q2 = mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)
        self.q1_t, self.q2_t = mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)
        self.q1_t.load_state_dict(self.q1.state_dict())
        self.q2_t.load_state_dict(self.q2.state_dict())
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.target_entropy = -float(act_dim)
        self.q_opt = torch.optim.Adam(list(self.q1.parameters()) + list(self.q2.parameters()), lr=3e-4)
        self.pi_opt = torch.optim.Adam(self.actor.parameters(), lr=3e-4)
        self.a_opt = torch.optim.Adam([self.log_alpha], lr=3e-4)
        cap = 100_000
        self.buf = {
            "o": np.zeros((cap, obs_dim), np.float32),
            "a": np.zeros((cap, act_dim), np.float32),
            "r": np.zeros(cap, np.float32),
            "o2": np.zeros((cap, obs_dim), np.float32),
            "d": np.zeros(cap, np.float32),
        }
        self.cap, self.n, self.ptr = cap, 0, 0
        self.obs, _ = self.env.reset(seed=seed)
        self.steps = 0

    def _policy(self, obs):
        mean, log_std = self.actor(obs).chunk(2, -1)
        std = log_std.clamp(-20, 2).exp()
        u = mean + std * self.torch.randn_like(mean)
        a = self.torch.tanh(u)
        logp = (-0.5 * ((u - mean) / std) ** 2 - log_std.clamp(-20, 2) - 0.5 * np.log(2 * np.pi)).sum(-1)
        logp = logp - (2 * (np.log(2) - u - self.torch.nn.functional.softplus(-2 * u))).sum(-1)
        return a, logp

    def run(self, steps: int) -> None:
        torch = self.torch
        for _ in range(steps):
            if self.steps < LEARNING_STARTS:
                action = self.env.action_space.sample()
            else:
                with torch.no_grad():
                    action = self._policy(torch.as_tensor(self.obs[None], dtype=torch.float32))[0][0].numpy()
            obs2, r, term, trunc, _ = self.env.step(action)
            b, i = self.buf, self.ptr
            b["o"][i], b["a"][i], b["r"][i], b["o2"][i], b["d"][i] = self.obs, action, r, obs2, float(term)
            self.ptr, self.n = (i + 1) % self.cap, min(self.n + 1, self.cap)
            self.obs = self.env.reset()[0] if term or trunc else obs2
            self.steps += 1
            if self.steps >= LEARNING_STARTS:
                self._update()

    def _update(self) -> None:
        torch = self.torch
        idx = self.rng.integers(0, self.n, 256)
        o, a, r, o2, d = (torch.as_tensor(self.buf[k][idx]) for k in ("o", "a", "r", "o2", "d"))
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = self._policy(o2)
            oa2 = torch.cat([o2, a2], -1)
            target = r + 0.99 * (1 - d) * (torch.min(self.q1_t(oa2), self.q2_t(oa2)).squeeze(-1) - alpha * logp2)
        oa = torch.cat([o, a], -1)
        q_loss = torch.nn.functional.huber_loss(self.q1(oa).squeeze(-1), target) + torch.nn.functional.huber_loss(
            self.q2(oa).squeeze(-1), target
        )
        self.q_opt.zero_grad()
        q_loss.backward()
        self.q_opt.step()
        pi, logp = self._policy(o)
        opi = torch.cat([o, pi], -1)
        pi_loss = (alpha * logp - torch.min(self.q1(opi), self.q2(opi)).squeeze(-1)).mean()
        self.pi_opt.zero_grad()
        pi_loss.backward()
        self.pi_opt.step()
        a_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.a_opt.zero_grad()
        a_loss.backward()
        self.a_opt.step()
        with torch.no_grad():
            for net, tgt in ((self.q1, self.q1_t), (self.q2, self.q2_t)):
                for p, tp in zip(net.parameters(), tgt.parameters()):
                    tp.mul_(0.995).add_(0.005 * p)


class PhaseTimer:
    """Wall time spent inside chosen methods (wrapped in place), for the per-env-step breakdown."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def wrap(self, obj, method: str, label: str) -> None:
        inner = getattr(obj, method)
        self.seconds.setdefault(label, 0.0)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - start

        setattr(obj, method, timed)

    def per_step_ms(self, steps: int) -> dict[str, float]:
        return {label: 1e3 * value / steps for label, value in self.seconds.items()}


def time_phases(runner, name: str) -> PhaseTimer:
    """Wrap the parts of one env step: acting + env (EnvRunner.sample), replay add/sample/priorities, the update."""
    timer = PhaseTimer()
    if name == "bare torch SAC":
        timer.wrap(runner, "_update", "update (incl. batch)")
        return timer
    algo = runner.algo
    timer.wrap(algo.env_runner_group.local_env_runner, "sample", "EnvRunner.sample (act + env step)")
    buffer = algo.local_replay_buffer
    for method, label in (
        ("add", "replay add"),
        ("sample", "replay sample"),
        ("update_priorities", "priority write-back"),
    ):
        timer.wrap(buffer, method, label)
    timer.wrap(algo.learner_group, "update", "LearnerGroup.update")
    return timer


class RLlibRunner:
    """An RLlib algorithm trained ``steps`` env steps at a time (iterations of 100 steps)."""

    def __init__(self, config) -> None:
        self.algo = config.build_algo()

    def run(self, steps: int) -> None:
        key = ("env_runners", "num_env_steps_sampled_lifetime")
        start = self.algo.metrics.peek(key, default=0)
        while self.algo.metrics.peek(key, default=0) - start < steps:
            self.algo.train()


def rllib_configs() -> dict:
    from ray.rllib.algorithms.sac import SACConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rllib_moeguide import MoEGuideConfig
    from rllib_moeguide.rllib.fast.catalog import PaperSACCatalog
    from rllib_moeguide.rllib.sac import PAPER_MODEL_CONFIG, PAPER_SAC_TRAINING

    def common(config):
        return (
            config.environment(ENV)
            .env_runners(num_env_runners=0)
            .training(**PAPER_SAC_TRAINING, num_steps_sampled_before_learning_starts=LEARNING_STARTS)
            .reporting(min_sample_timesteps_per_iteration=100, min_time_s_per_iteration=0)
            .debugging(seed=0)
        )

    stock = common(SACConfig()).rl_module(
        rl_module_spec=RLModuleSpec(catalog_class=PaperSACCatalog), model_config=PAPER_MODEL_CONFIG
    )
    moe = dict(
        method="moe_guide",
        demos="shipped:Hopper-v5",
        num_experts=2,
        bottleneck=4,
        l_min=0.03,
        l_max=0.05,
        steepness=100,
        scale=2,
        similarity_epochs=300,
    )
    uniform = {"type": "EpisodeReplayBuffer", "capacity": 1_000_000}
    return {
        "stock RLlib SAC": stock,
        "fast path, er": common(MoEGuideConfig()).moe_guide(method="er"),
        "fast path, moe_guide": common(MoEGuideConfig()).moe_guide(**moe),
        # Thresholds below any state's loss: R_sim = 0 everywhere, so the run follows er's trajectory exactly (same
        # seed, same rewards) while doing all of guidance's work -- the difference is guidance's cost alone.
        ZERO: common(MoEGuideConfig()).moe_guide(**{**moe, "l_min": 1e-9, "l_max": 2e-9}),
        "fast path, er, uniform replay": common(MoEGuideConfig())
        .training(replay_buffer_config=uniform)
        .moe_guide(method="er"),
        "fast path, er, stock learner": common(MoEGuideConfig()).moe_guide(method="er").fast_path(learner="rllib"),
        "fast path, er, 4 env steps per training step": common(MoEGuideConfig())
        .env_runners(rollout_fragment_length=4)
        .moe_guide(method="er"),
        RLLIB_SAMPLER: common(MoEGuideConfig()).moe_guide(method="er").fast_path(sampler="rllib"),
        COMPILED: common(MoEGuideConfig()).moe_guide(method="er").fast_path(compile=True),
        COMPILED_UNIFORM: common(MoEGuideConfig())
        .training(replay_buffer_config=uniform)
        .moe_guide(method="er")
        .fast_path(compile=True),
    }


COMPILED, COMPILED_UNIFORM = "fast path, er, compiled", "fast path, er, uniform replay, compiled"
#: The fast path with RLlib's connector pipelines piece by piece (fast_path(sampler="rllib"); the others: "lean").
RLLIB_SAMPLER = "fast path, er, RLlib sampler"
VARIANTS = (
    "bare torch SAC",
    "stock RLlib SAC",
    "fast path, er",
    "fast path, moe_guide",
    ZERO,
    "fast path, er, uniform replay",
    "fast path, er, stock learner",
    "fast path, er, 4 env steps per training step",
    RLLIB_SAMPLER,
    COMPILED,
    COMPILED_UNIFORM,
)
#: --learner-set (the compiled-learner issue): the bare loop and the fast path eager/compiled x prioritized/uniform.
LEARNER_SET = (
    "bare torch SAC",
    "fast path, er",
    "fast path, er, uniform replay",
    RLLIB_SAMPLER,
    COMPILED,
    COMPILED_UNIFORM,
)
GOAL_COMPILED, GOAL_EAGER_PER = 1.0, 0.9


def measure(name: str, steps: int) -> dict:
    """Build one variant in this process, warm it past learning start; env steps/s over ``steps``.

    For ``moe_guide`` also the cost of what guidance adds per env step, timed on its own
    (low noise, unlike the difference of two steps/s figures): R_sim of one incoming
    transition, as the replay buffer computes it when the transition is added.
    """
    if name == "bare torch SAC":
        runner = BareSAC()
    else:
        import ray

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        runner = RLlibRunner(rllib_configs()[name])
    runner.run(LEARNING_STARTS + 100)  # warm-up: past learning start, first updates
    timer = time_phases(runner, name) if name in LEARNER_SET else None
    start = time.perf_counter()
    runner.run(steps)
    elapsed = time.perf_counter() - start
    result = {"steps_per_s": steps / elapsed}
    if timer is not None:  # where an env step's time goes (the rest: the training step's own work, metrics, iteration)
        phases = timer.per_step_ms(steps)
        phases["rest"] = 1e3 * elapsed / steps - sum(phases.values())
        result["phases_ms"] = phases
    if name != "bare torch SAC":  # equal counts for er and "R_sim = 0": the same trajectory
        result["episodes"] = int(runner.algo.metrics.peek(("env_runners", "num_episodes_lifetime"), default=0))
    if name in (COMPILED, COMPILED_UNIFORM):  # compiled indeed, and what the first update's compile cost
        functions = [
            f
            for f in runner.algo.learner_group._learner.__dict__.get("_moe_guide_compiled", {}).values()
            if f is not None
        ]
        if not functions or not functions[0].active:
            raise RuntimeError(
                f"{name}: the update did not run compiled ({functions[0].failure if functions else 'no compiled loss'})"
            )
        result["compile_s"] = functions[0].compile_seconds
    if name.startswith("fast path, moe_guide"):
        similarity = runner.algo.local_replay_buffer.similarity
        state = np.zeros((1, similarity.obs_dim), dtype=np.float32)
        for _ in range(100):
            similarity(state)
        start, n = time.perf_counter(), 2000
        for _ in range(n):
            similarity(state)
        result["r_sim_us"] = (time.perf_counter() - start) / n * 1e6
    return result


GUIDED_PAIR = ("fast path, er", ZERO, "fast path, moe_guide")


def guidance_cost(rates: dict, r_sim_us: list) -> tuple[list[float], float]:
    """Per-round ``R_sim = 0`` / er ratios (the rounds interleave the variants, so each compares runs made side by
    side) and R_sim per added transition, timed alone, as a share of a fast-path er env step."""
    per_round = [g / e for g, e in zip(rates[ZERO], rates["fast path, er"])]
    return per_round, statistics.median(r_sim_us) * 1e-6 * statistics.median(rates["fast path, er"])


def run_rounds(variants: tuple, args) -> dict:
    """Measure ``variants`` (names of :data:`VARIANTS`) in fresh processes, ``args.rounds`` interleaved rounds (order
    reversed every other round); returns per variant its rates and what the children reported."""
    if any(name in (COMPILED, COMPILED_UNIFORM) for name in variants) and "TORCHINDUCTOR_CACHE_DIR" not in os.environ:
        # A fresh inductor cache: the first compiled process compiles cold (its time is reported), later ones from it.
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench_throughput_inductor_")
    out = {
        "rates": {name: [] for name in variants},
        "compile_s": {name: [] for name in variants},
        "phases": {name: [] for name in variants},
        "r_sim_us": [],
        "episodes": {name: set() for name in variants},
    }
    for round_ in range(args.rounds):
        order = variants if round_ % 2 == 0 else tuple(reversed(variants))
        for name in order:
            steps = getattr(args, "stock_steps", args.steps) if name == "stock RLlib SAC" else args.steps
            result = run_child(__file__, ["--variant", name, "--steps", steps], f"throughput: variant {name!r}")
            rate = result["steps_per_s"]
            out["rates"][name].append(rate)
            if "r_sim_us" in result:
                out["r_sim_us"].append(result["r_sim_us"])
            if "episodes" in result:
                out["episodes"][name].add(result["episodes"])
            if "compile_s" in result:
                out["compile_s"][name].append(result["compile_s"])
            if "phases_ms" in result:
                out["phases"][name].append(result["phases_ms"])
            print(
                f"round {round_ + 1}/{args.rounds}  {name:<30} {steps} steps: {rate:6.1f} steps/s  "
                f"({result.get('episodes', '-')} episodes)",
                flush=True,
            )
    return out


def round_parser(description: str, *, rounds: int, steps: int) -> argparse.ArgumentParser:
    """The options every throughput script shares: ``--rounds``, ``--steps``, ``--note``, ``--no-write``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--rounds", type=int, default=rounds, help="timed rounds per variant (interleaved)")
    parser.add_argument("--steps", type=int, default=steps, help="env steps per variant per round")
    add_note_option(parser)
    parser.add_argument("--no-write", action="store_true", help="print only")
    return parser


#: Modes that were flags of this script and are scripts of their own now.
MOVED = {
    "--guided-only": "bench/throughput_guided.py",
    "--learner-set": "bench/throughput_learners.py",
    "--sampler-ab": "bench/throughput_sampler.py",
}


def main() -> int:
    for flag, script in MOVED.items():
        if flag in sys.argv[1:]:
            print(f"error: {flag} is its own script now: python {script} (same options)", file=sys.stderr)
            return 2
    parser = round_parser(__doc__.split("\n\n")[0], rounds=3, steps=400)
    parser.add_argument("--stock-steps", type=int, default=100, help="env steps per round for stock RLlib SAC (slow)")
    parser.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)  # child mode: one measurement
    args = parser.parse_args()
    if args.variant:
        print(json.dumps(measure(args.variant, args.steps)))
        return 0

    # Each measurement runs in a fresh process: several RLlib algorithms in one process slow
    # each other down (background threads per algorithm; measured -15..-40 %), and users
    # run one algorithm per process.
    measured = run_rounds(VARIANTS, args)
    rates, r_sim_us = measured["rates"], measured["r_sim_us"]
    med = {name: statistics.median(r) for name, r in rates.items()}
    bare = med["bare torch SAC"]
    fast_ratio = med["fast path, er"] / bare
    # The goal is on guidance's cost: the R_sim = 0 run follows er's trajectory (active guidance changes the
    # agent's episodes, hence resets and per-step work, which is behaviour rather than cost).
    guided_ratio = med[ZERO] / med["fast path, er"]
    per_round, r_sim_share = guidance_cost(rates, r_sim_us)
    print(
        f"fast path (er) / bare = {fast_ratio:.2f} (goal >= {GOAL_BARE}); moe_guide / er = {guided_ratio:.3f} "
        f"(goal >= {GOAL_GUIDED}); "
        f"per round {', '.join(f'{r:.3f}' for r in per_round)}; R_sim per added transition "
        f"{statistics.median(r_sim_us):.0f} us "
        f"= {100 * r_sim_share:.1f} % of an er env step"
    )
    body = [
        f"{ENV}, batch 256, 2 x 256 ReLU actor and twin critics (concat critic), one update per env step, one env, "
        f"no remote workers; {args.rounds} interleaved rounds of {args.steps} env steps ({args.stock_steps} "
        "for stock RLlib) "
        f"after a warm-up past learning start ({LEARNING_STARTS}), each measurement in a fresh process. "
        "Steps/s include env stepping, acting, replay and updates.",
        "",
        f"**fast path (er) / bare torch = {fast_ratio:.2f} — goal >= {GOAL_BARE} "
        f"{'met' if fast_ratio >= GOAL_BARE else 'NOT met'}. "
        f"fast path moe_guide (R_sim = 0, er's trajectory) / er = {guided_ratio:.3f} — goal >= {GOAL_GUIDED} "
        f"{'met' if guided_ratio >= GOAL_GUIDED else 'NOT met'}.**",
        "",
        "| variant | median env steps/s | vs bare torch | per round |",
        "|---|---:|---:|---|",
        *[
            f"| {name} | {med[name]:.1f} | {med[name] / bare:.2f} | {', '.join(f'{r:.1f}' for r in rates[name])} |"
            for name in rates
        ],
        "",
        f"moe_guide (R_sim = 0) / er per round (side-by-side runs): {', '.join(f'{r:.3f}' for r in per_round)} "
        f"(median {statistics.median(per_round):.3f}). "
        "What guidance adds per env step, timed on its own: R_sim of the incoming transition, "
        f"{statistics.median(r_sim_us):.0f} us "
        f"(median over rounds) = {100 * r_sim_share:.1f} % of a fast-path er env step -- a ratio of "
        f"{1 / (1 + r_sim_share):.3f} "
        "if nothing else differed (the sampled bonus, beta_t * R_sim[idx], is one vector operation per batch).",
    ]
    if not args.no_write:
        write_section("throughput", "\n".join(body), notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
