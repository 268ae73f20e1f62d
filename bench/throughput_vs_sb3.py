"""Env steps/s of SAC on Hopper-v5 side by side: a bare torch loop, Stable-Baselines3, SBX (JAX), this package's
fast path.

    pip install "stable-baselines3>=2.4"      # bench-only (pip install -e .[bench])
    python bench/throughput_vs_sb3.py --setup-sbx   # once: the bench-only virtualenv .venv-sbx for SBX (JAX)
    python bench/throughput_vs_sb3.py [--rounds 4] [--steps 1000] [--no-sbx] [--no-write] [--note TEXT]
    python bench/throughput_vs_sb3.py --ab [--rounds 8] [--steps 300]   # lean EnvRunner / one-batch update A/B,
      one process
    python bench/throughput_vs_sb3.py --env-loop [--rounds 4] [--steps 1000]   # the env loop alone: one env step
      per sample() call (as the training step samples) vs --steps per call
    python bench/throughput_vs_sb3.py --threads 1      # every torch row with one thread (default: torch's, 2 here;
      SBX always runs XLA's own threads)
    python bench/throughput_vs_sb3.py --rows "fast path, uniform, JAX update" ...   # only these rows (and the
      bare loop, SB3, SBX and the uniform fast path, the ratios' denominators)
    python bench/throughput_vs_sb3.py --breakdown ...  # also each part of the fast-path rows' env step (own section)

The same settings everywhere (as in bench/throughput.py): Hopper-v5, one env, batch 256,
2 x 256 ReLU actor and twin critics, Adam lr 3e-4, tau 0.005, gamma 0.99, automatic
entropy, one gradient update per env step, learning from step 256, CPU, torch's default
threads (``--threads N``: every torch row with N intra-op threads, checked after the timed steps; SBX's row runs XLA's
own thread pool either way, as a user gets it). Rows:

* ``bare torch SAC``: bench/throughput.py's CleanRL-style loop (numpy ring buffer, uniform);
* ``SB3 SAC``: ``stable_baselines3.SAC("MlpPolicy", ..., net_arch=[256, 256], buffer_size=100_000,
  train_freq=1, gradient_steps=1, learning_starts=256)`` (uniform replay; SB3's defaults otherwise);
* ``SBX SAC (JAX)``: ``sbx.SAC`` with the same arguments (bench/sbx_sac.py), run by the interpreter of the
  bench-only virtualenv ``.venv-sbx`` (``--setup-sbx`` makes it; JAX is never a dependency of the package):
  the fastest SAC a user can install for a CPU -- the whole update is one XLA executable;
* ``fast path, uniform``: ``MoEGuideConfig`` (method ``er``: plain SAC) with uniform replay, like
  the two above -- the like-for-like row;
* ``fast path, prioritized``: the same with RLlib's default prioritized replay;
* ``fast path, uniform, RLlib EnvRunner``: ``fast_path(env_runner="rllib")`` (RLlib's own
  ``SingleAgentEnvRunner`` in place of the lean one): what the lean runner gives;
* ``fast path, uniform, glibc allocator defaults``: ``fast_path(keep_freed_memory=False)``: what keeping freed
  memory for reuse gives (the other fast rows keep it, the default; the bare loop and SB3 run on glibc's defaults);
* ``fast path, uniform, torch's BLAS GEMMs``: ``fast_path(gemm="blas")``: the learner's GEMMs by torch's MKL, where
  the other fast rows take ``gemm="auto"`` (oneDNN on a non-Intel CPU with AVX-512, torch's BLAS elsewhere: the
  section says which);
* ``fast path, uniform, compiled update``: ``fast_path(compile=True)``: the update's forward pass, loss and
  backward as one ``torch.compile``-d function (with ``gemm="auto"``'s products as custom ops), compiled during the
  warm-up (inductor's on-disk cache shortens that in later rounds; never timed);
* ``fast path, uniform, JAX update`` / ``fast path, prioritized, JAX update``: ``fast_path(update="jax")``: the whole
  SAC update as one ``jax.jit`` program (:mod:`rllib_moeguide.rllib.fast.jax_update`; JAX from the package's
  ``jax`` extra, in this interpreter), jit-compiled during the warm-up, with torch's intra-op threads at 1 beside it
  (``fast_path(jax_torch_threads=1)``, the default: torch only acts there, a batch-1 policy forward);
* ``..., JAX update, torch's threads``: the same with ``fast_path(jax_torch_threads=None)`` (torch's threads as they
  are: 2 here), and ``..., torch's threads, passive OpenMP``: that with ``OMP_WAIT_POLICY=PASSIVE`` in the child's
  environment (torch's OpenMP workers sleep after a parallel region instead of spinning): what torch's idle workers
  take from XLA's thread pool on a 2-core box;

Each row also says where its time goes per env step: the update (replay sampling and the gradient step: SB3's and
SBX's ``train``, the bare loop's ``_update``, the fast path's ``buffer.sample`` + ``learner.update``) and the rest
(the env loop -- policy forward, ``env.step``, storing the transition -- and bookkeeping).

Each measurement is a fresh process (build, warm-up past learning start, timed steps); rounds
interleave the rows (order reversed every other round) so drift of this shared box hits all
alike; ratios are medians of per-round ratios. Run it on an idle box. Goals: fast
path >= 0.95 x the bare loop and >= 1.2 x SB3, like for like (uniform replay); the JAX update >= 1.0 x SBX with uniform
replay and >= 0.95 x with the prioritized default (issue 61).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sbx_sac  # noqa: E402  (imports nothing of JAX until it measures)
from results import run_child, write_section  # noqa: E402
from sbx_sac import SAC_KWARGS  # noqa: E402
from throughput import ENV, LEARNING_STARTS, BareSAC, RLlibRunner, rllib_configs, round_parser  # noqa: E402

if (sbx_sac.ENV, sbx_sac.LEARNING_STARTS) != (ENV, LEARNING_STARTS):
    raise SystemExit("bench/sbx_sac.py and bench/throughput.py disagree on the env or the learning start")

GOAL_BARE, GOAL_SB3, GOAL_SBX, GOAL_SBX_PRIORITIZED = 0.95, 1.2, 1.0, 0.95
BARE, SB3, SBX = "bare torch SAC", "SB3 SAC", "SBX SAC (JAX)"
UNIFORM, PRIORITIZED, RLLIB_RUNNER, GLIBC, BLAS, COMPILED = (
    "fast path, uniform",
    "fast path, prioritized",
    "fast path, uniform, RLlib EnvRunner",
    "fast path, uniform, glibc allocator defaults",
    "fast path, uniform, torch's BLAS GEMMs",
    "fast path, uniform, compiled update",
)
JAX_UNIFORM, JAX_PRIORITIZED = "fast path, uniform, JAX update", "fast path, prioritized, JAX update"
JAX_TORCH_THREADS, JAX_PASSIVE = (
    "fast path, uniform, JAX update, torch's threads",
    "fast path, uniform, JAX update, torch's threads, passive OpenMP",
)
JAX_ROWS = (JAX_UNIFORM, JAX_PRIORITIZED, JAX_TORCH_THREADS, JAX_PASSIVE)
ROWS = (BARE, SB3, SBX, UNIFORM, PRIORITIZED, RLLIB_RUNNER, GLIBC, BLAS, COMPILED, *JAX_ROWS)
#: Environment variables a row's child process starts with (read by libraries at load, not settable later).
ROW_ENV = {JAX_PASSIVE: {"OMP_WAIT_POLICY": "PASSIVE"}}
#: torch intra-op threads a row sets itself, whatever --threads says.
ROW_THREADS = {JAX_UNIFORM: 1, JAX_PRIORITIZED: 1}  # fast_path(jax_torch_threads=1), the JAX update's default
#: The rows every report needs (the ratios' denominators).
REQUIRED = (BARE, SB3, UNIFORM)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The bench-only virtualenv of the SBX row, and what goes into it (CPU torch first: SB3 asks for torch, and a plain
#: torch requirement would take a CUDA build of several GB).
SBX_VENV = os.path.join(ROOT, ".venv-sbx")
SBX_PACKAGES = (("torch==2.13.0",), ("sbx-rl==0.28.0", "jax[cpu]", "gymnasium[mujoco]>=1.0"))


def sbx_python() -> str:
    return os.path.join(SBX_VENV, "bin", "python")


def setup_sbx() -> int:
    """``--setup-sbx``: make (or complete) .venv-sbx and say what it holds."""
    import subprocess

    if not os.path.isfile(sbx_python()):
        print(f"creating {SBX_VENV} ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", SBX_VENV], check=True)
    for packages in SBX_PACKAGES:
        print(f"installing {' '.join(packages)} into {SBX_VENV} ...", flush=True)
        subprocess.run(
            [sbx_python(), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *packages], check=True
        )
    versions = subprocess.run(
        [
            sbx_python(),
            "-c",
            "import sbx, jax, stable_baselines3; print(sbx.__version__, jax.__version__, "
            "stable_baselines3.__version__)",
        ],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    print(f"{SBX_VENV}: sbx {versions[0]}, jax {versions[1]}, stable-baselines3 {versions[2]}")
    return 0


class SB3Runner:
    """Stable-Baselines3's SAC with the shared settings, trained ``steps`` env steps per call (one continuing run)."""

    def __init__(self, seed: int = 0) -> None:
        try:
            import gymnasium as gym
            from stable_baselines3 import SAC
        except ImportError as err:
            raise SystemExit(
                f"bench/throughput_vs_sb3.py needs Stable-Baselines3 ({err}): pip install 'stable-baselines3>=2.4'"
            ) from err
        self.model = SAC("MlpPolicy", gym.make(ENV), **SAC_KWARGS, device="cpu", seed=seed, verbose=0)
        self.started = False

    def run(self, steps: int) -> None:
        self.model.learn(total_timesteps=steps, reset_num_timesteps=not self.started, progress_bar=False)
        self.started = True


def make_runner(name: str):
    if name == BARE:
        return BareSAC()
    if name == SB3:
        return SB3Runner()
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    configs = rllib_configs()
    prioritized = name in (PRIORITIZED, JAX_PRIORITIZED)
    config = configs["fast path, er"] if prioritized else configs["fast path, er, uniform replay"]
    if name == RLLIB_RUNNER:
        config.fast_path(env_runner="rllib")
    if name == GLIBC:
        config.fast_path(keep_freed_memory=False)
    if name == BLAS:
        config.fast_path(gemm="blas")
    if name == COMPILED:  # compiles in the warm-up's first update (inductor's cache makes later rounds quicker)
        config.fast_path(compile=True)
    jax_row = name in JAX_ROWS
    if jax_row:  # jit-compiles in the warm-up's first update
        config.fast_path(update="jax")
    if name in (JAX_TORCH_THREADS, JAX_PASSIVE):
        config.fast_path(jax_torch_threads=None)
    runner = RLlibRunner(config)
    expected = "SingleAgentEnvRunner" if name == RLLIB_RUNNER else "LeanSingleAgentEnvRunner"
    actual = type(runner.algo.env_runner_group.local_env_runner).__name__
    if actual != expected:
        raise RuntimeError(f"{name}: the EnvRunner is {actual}, expected {expected}")
    from rllib_moeguide.similarity import memory

    if memory._applied is not (None if name == GLIBC else True):  # None: never applied in this process
        raise RuntimeError(f"{name}: freed memory kept = {memory._applied}, not what the row says")
    from rllib_moeguide.rllib.fast.gemm import OneDNNLinear, resolve_gemm

    onednn = any(
        isinstance(m, OneDNNLinear) for m in runner.algo.learner_group._learner.module["default_policy"].modules()
    )
    if onednn != (name != BLAS and not jax_row and resolve_gemm("auto") == "onednn"):  # JAX: no torch products
        raise RuntimeError(f"{name}: the learner's GEMMs {'are' if onednn else 'are not'} oneDNN's, not what it says")
    if name == COMPILED:
        runner.run(LEARNING_STARTS + 1)  # the first update compiles: check it did
        functions = runner.algo.learner_group._learner.__dict__.get("_moe_guide_compiled", {}).values()
        if not any(f is not None and f.active for f in functions):
            raise RuntimeError(f"{name}: the update did not run compiled")
    if jax_row:
        runner.run(LEARNING_STARTS + 1)  # the first update jit-compiles: check the JAX update ran
        if not runner.algo.learner_group._learner.jax_updates:
            raise RuntimeError(f"{name}: the update did not run in JAX")
    return runner


def checked_threads(name: str, threads: int | None) -> int:
    """torch's intra-op threads now; with ``--threads``, an error if a library reset them (the row would not be
    what it says)."""
    import torch

    if threads and torch.get_num_threads() != threads:
        raise RuntimeError(f"{name}: --threads {threads} asked, torch ran with {torch.get_num_threads()}")
    return torch.get_num_threads()


def _timed(owner, attribute: str, total: list) -> None:
    """Wrap ``owner.attribute`` (a bound method) so its wall time adds up in ``total[0]``."""
    function = getattr(owner, attribute)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - start

    setattr(owner, attribute, wrapper)


def time_updates(runner, total: list) -> None:
    """Time each row's update (replay sampling and the gradient step) into ``total[0]``."""
    if isinstance(runner, BareSAC):
        _timed(runner, "_update", total)
    elif isinstance(runner, SB3Runner):
        _timed(runner.model, "train", total)
    else:
        algo = runner.algo
        _timed(algo.local_replay_buffer, "sample", total)
        _timed(algo.learner_group._learner, "update", total)


#: ``--breakdown``'s parts of an RLlib row's env step, each the wall time of one call (nested ones inside their
#: caller's): (label, what is wrapped). The report derives the exclusive times from them.
BREAKDOWN_PARTS = (
    ("env runner sample", "the local EnvRunner's sample(): policy forward, env.step, the episode"),
    ("buffer add", "the replay buffer's add(): R_sim scored as transitions enter"),
    ("buffer sample", "the replay buffer's sample(): the batch, β's bonus applied"),
    ("learner.update", "the Learner's update(): batch to tensors, hooks, metrics, the gradient step"),
    (
        "gradient step",
        "the Learner's _possibly_compiled_update: the losses, backward and Adam (torch) or the batch "
        "conversion and the JAX update",
    ),
    ("JAX update call", "JaxSACUpdate.__call__: the jitted program with its host copies in and out"),
    ("actor to torch", "JaxSACUpdate.actor_to_torch: the actor's new weights into the torch module"),
    ("priority write-back", "the replay buffer's update_priorities()"),
    ("weight sync", "the training step's _sync_weights: the Learner's weights to the EnvRunner"),
)


def time_parts(runner, totals: dict[str, list]) -> None:
    """``--breakdown``: wrap each of :data:`BREAKDOWN_PARTS` that this RLlib row has, its wall time into
    ``totals[label][0]``."""
    algo = runner.algo
    learner = algo.learner_group._learner
    buffer = algo.local_replay_buffer
    targets = {
        "env runner sample": (algo.env_runner_group.local_env_runner, "sample"),
        "buffer add": (buffer, "add"),
        "buffer sample": (buffer, "sample"),
        "learner.update": (learner, "update"),
        "gradient step": (learner, "_possibly_compiled_update"),
        "priority write-back": (buffer, "update_priorities"),
        "weight sync": (algo._fast_step, "_sync_weights"),
    }
    for label, (owner, attribute) in targets.items():
        totals[label] = [0.0]
        _timed(owner, attribute, totals[label])
    if learner.jax_updates:  # patched on the class: __call__ is looked up on the type
        from rllib_moeguide.rllib.fast.jax_update import JaxSACUpdate

        for label, attribute in (("JAX update call", "__call__"), ("actor to torch", "actor_to_torch")):
            totals[label] = [0.0]
            _timed(JaxSACUpdate, attribute, totals[label])


def measure(name: str, steps: int, threads: int | None = None, breakdown: bool = False) -> dict:
    import torch

    threads = ROW_THREADS.get(name, threads)
    if threads:
        torch.set_num_threads(threads)
    for key, value in ROW_ENV.get(name, {}).items():
        if os.environ.get(key) != value:
            raise RuntimeError(f"{name}: the child was started without {key}={value}")
    runner = make_runner(name)
    update = [0.0]
    time_updates(runner, update)
    runner.run(LEARNING_STARTS + 100)  # warm-up: past learning start, first updates
    totals: dict[str, list] = {}
    if breakdown and isinstance(runner, RLlibRunner):
        time_parts(runner, totals)
    update[0] = 0.0
    start = time.perf_counter()
    runner.run(steps)
    elapsed = time.perf_counter() - start
    result = {
        "steps_per_s": steps / elapsed,
        "update_ms": 1e3 * update[0] / steps,
        "env_loop_ms": 1e3 * (elapsed - update[0]) / steps,
        "threads": checked_threads(name, threads),
    }
    if totals:
        result["parts_ms"] = {label: 1e3 * total[0] / steps for label, total in totals.items()}
        result["parts_ms"]["total"] = 1e3 * elapsed / steps
    return result


def env_loop(args) -> int:
    """``--env-loop``: the fast path's env loop alone (no updates), sampled one env step per ``sample()`` call -- as
    its training step samples at one update per env step -- and ``--steps`` per call; ms per env step, median of
    ``--rounds`` rounds, alternated. The difference is the per-call cost (connectors' setup, cutting the ongoing
    episode into the returned chunk, the call's bookkeeping)."""
    import ray
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    config = rllib_configs()["fast path, er, uniform replay"]
    config.training(num_steps_sampled_before_learning_starts=10**9)  # never updates: the env loop alone
    runner = RLlibRunner(config).algo.env_runner_group.local_env_runner
    runner.sample(num_timesteps=LEARNING_STARTS, random_actions=False)  # warm-up
    ms = {"one env step per call": [], f"{args.steps} env steps per call": []}
    for round_ in range(args.rounds):
        for name in ms if round_ % 2 == 0 else reversed(list(ms)):
            start = time.perf_counter()
            if name.startswith("one"):
                for _ in range(args.steps):
                    runner.sample(num_timesteps=1)
            else:
                runner.sample(num_timesteps=args.steps)
            ms[name].append(1e3 * (time.perf_counter() - start) / args.steps)
    lines = ["| sampling | ms per env step (median) | per round |", "|---|---:|---|"]
    for name, values in ms.items():
        lines.append(f"| {name} | {statistics.median(values):.3f} | {', '.join(f'{v:.3f}' for v in values)} |")
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        body = (
            f"The fast path's env loop alone ({ENV}, the lean EnvRunner, its policy forward and connectors, no "
            "updates), "
            f"{args.rounds} rounds of {args.steps} env steps per form, alternated, one process. One step per call is "
            "how the training step samples at one update per env step.\n\n" + table
        )
        write_section("throughput env loop", body, notes=args.note, threads=args.threads)
    return 0


AB_VARIANTS = (("lean", True), ("rllib", True), ("lean", False), ("rllib", False))


def ab_label(runner: str, one_batch: bool) -> str:
    return f"{runner} EnvRunner, {'one-batch' if one_batch else 'RLlib'} update"


def in_process_ab(args) -> int:
    """``--ab``: the lean EnvRunner and the one-batch update against RLlib's, switched inside one algorithm.

    One fast-path algorithm (uniform replay) trains throughout; every ``--steps`` env steps
    its local EnvRunner's class (``LeanSingleAgentEnvRunner`` <-> RLlib's ``SingleAgentEnvRunner``:
    the lean class only adds methods and buffers, flushed before a switch) and its learner's
    ``one_batch_update`` switch change, over the four combinations, order reversed every other
    round -- the trajectory and the box's drift are shared, so small differences show.
    """
    import ray
    import torch
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from rllib_moeguide.rllib.fast.env_runner import LeanSingleAgentEnvRunner

    if args.threads:
        torch.set_num_threads(args.threads)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    runner = RLlibRunner(rllib_configs()["fast path, er, uniform replay"])
    runner.run(LEARNING_STARTS + 100)
    env_runner = runner.algo.env_runner_group.local_env_runner
    learner = runner.algo.learner_group._learner
    if type(env_runner) is not LeanSingleAgentEnvRunner:
        raise RuntimeError(f"--ab: the fast path built a {type(env_runner).__name__}")
    rates = {variant: [] for variant in AB_VARIANTS}
    for round_ in range(args.rounds):
        for variant in AB_VARIANTS if round_ % 2 == 0 else tuple(reversed(AB_VARIANTS)):
            kind, one_batch = variant
            if isinstance(env_runner, LeanSingleAgentEnvRunner):
                env_runner.flush_metrics()
            env_runner.__class__ = LeanSingleAgentEnvRunner if kind == "lean" else SingleAgentEnvRunner
            learner.one_batch_update = one_batch
            start = time.perf_counter()
            runner.run(args.steps)
            rates[variant].append(args.steps / (time.perf_counter() - start))
            print(
                f"round {round_ + 1}/{args.rounds}  {ab_label(*variant):<36} {rates[variant][-1]:6.1f} env steps/s",
                flush=True,
            )
    env_runner.__class__ = LeanSingleAgentEnvRunner
    checked_threads("--ab", args.threads)
    base = ("rllib", False)

    def vs_base(variant):
        return statistics.median(a / b for a, b in zip(rates[variant], rates[base]))

    verdict = (
        f"lean EnvRunner + one-batch update / RLlib's EnvRunner + update = {vs_base(('lean', True)):.3f} env steps/s "
        f"(median of {args.rounds} per-round ratios); the EnvRunner alone {vs_base(('lean', False)):.3f}, "
        f"the update alone {vs_base(('rllib', True)):.3f}"
    )
    print(verdict)
    body = [
        f"{ENV}, the fast path (er, uniform replay, eager) as in the throughput rows; one algorithm whose "
        "local EnvRunner class "
        f"and learner update switch every {args.steps} env steps over the four combinations, {args.rounds} "
        "rounds (order "
        "reversed every other round): all share the trajectory and the box's drift.",
        "",
        f"**{verdict}.**",
        "",
        "| variant | median env steps/s | vs RLlib's both (median per round) | per round |",
        "|---|---:|---:|---|",
        *[
            f"| {ab_label(*v)} | {statistics.median(rates[v]):.1f} | {vs_base(v):.3f} | "
            f"{', '.join(f'{r:.1f}' for r in rates[v])} |"
            for v in AB_VARIANTS
        ],
    ]
    if not args.no_write:
        write_section(
            "throughput: lean EnvRunner and one-batch update, in one process",
            "\n".join(body),
            notes=args.note,
            threads=args.threads,
        )
    return 0


def auto_gemm_text() -> str:
    """What ``fast_path(gemm="auto")`` chose on this machine."""
    sys.path.insert(0, ROOT)
    from rllib_moeguide.rllib.fast.gemm import resolve_gemm

    return f"here: {resolve_gemm('auto')}"


def threads_text(threads: dict[str, set[int]]) -> str:
    """ "N torch thread(s) in every row" when all rows ran alike, else each row's counts."""
    seen = set().union(*threads.values())
    if len(seen) == 1:
        return f"{seen.pop()} torch thread(s) in every row"
    return "torch threads per row: " + ", ".join(
        f"{name} {'/'.join(map(str, sorted(n)))}" for name, n in threads.items()
    )


def run_rounds(args, rows: tuple[str, ...]) -> tuple[dict, dict, dict, str | None, dict]:
    """Every row once per round, a fresh process each, order reversed every other round: env steps/s, (env loop ms,
    update ms) and torch's threads per row and round, and SBX's versions (None without its row)."""
    rates: dict[str, list[float]] = {name: [] for name in rows}
    parts: dict[str, list[tuple[float, float]]] = {name: [] for name in rows}  # (env loop ms, update ms) per round
    breakdown: dict[str, list[dict]] = {}  # --breakdown: each RLlib row's parts_ms per round
    threads: dict[str, set[int]] = {
        name: set() for name in rows if name != SBX
    }  # torch's threads per row, as each child ran
    sbx_versions = None
    for round_ in range(args.rounds):
        for name in rows if round_ % 2 == 0 else tuple(reversed(rows)):
            if name == SBX:
                result = run_child(
                    os.path.join(ROOT, "bench", "sbx_sac.py"),
                    ["--steps", args.steps],
                    f"throughput_vs_sb3: row {name!r}",
                    python=sbx_python(),
                )
                sbx_versions = f"sbx {result['sbx']}, jax {result['jax']} ({', '.join(result['devices'])})"
            else:
                extra = (["--threads", args.threads] if args.threads else []) + (
                    ["--breakdown"] if args.breakdown else []
                )
                result = run_child(
                    __file__,
                    ["--row", name, "--steps", args.steps, *extra],
                    f"throughput_vs_sb3: row {name!r}",
                    env=ROW_ENV.get(name),
                )
                threads[name].add(result["threads"])
                if "parts_ms" in result:
                    breakdown.setdefault(name, []).append(result["parts_ms"])
            rates[name].append(result["steps_per_s"])
            parts[name].append((result["env_loop_ms"], result["update_ms"]))
            print(
                f"round {round_ + 1}/{args.rounds}  {name:<38} {rates[name][-1]:6.1f} env steps/s  (env loop "
                f"{result['env_loop_ms']:.2f} ms, "
                f"update {result['update_ms']:.2f} ms per env step)",
                flush=True,
            )
    return rates, parts, threads, sbx_versions, breakdown


#: ``--breakdown``'s table: (row label, how it is derived from the timed calls) -- exclusive times, so they add up.
EXCLUSIVE_PARTS = (
    ("env runner sample", lambda p: p["env runner sample"]),
    ("buffer add (R_sim at entry)", lambda p: p["buffer add"]),
    ("buffer sample", lambda p: p["buffer sample"]),
    ("learner.update around the step (tensors, hooks, metrics)", lambda p: p["learner.update"] - p["gradient step"]),
    ("gradient step: torch losses, backward, Adam", lambda p: None if "JAX update call" in p else p["gradient step"]),
    (
        "gradient step: batch to numpy, stats to torch",
        lambda p: p["gradient step"] - p["JAX update call"] if "JAX update call" in p else None,
    ),
    (
        "JAX: jitted program, host copies in, device_get out",
        lambda p: p["JAX update call"] - p["actor to torch"] if "JAX update call" in p else None,
    ),
    ("JAX: actor weights into the torch module", lambda p: p.get("actor to torch")),
    ("priority write-back", lambda p: p["priority write-back"]),
    ("weight sync to the EnvRunner", lambda p: p["weight sync"]),
    (
        "the rest (training loop, metrics, iteration)",
        lambda p: (
            p["total"]
            - sum(
                p[k]
                for k in (
                    "env runner sample",
                    "buffer add",
                    "buffer sample",
                    "learner.update",
                    "priority write-back",
                    "weight sync",
                )
            )
        ),
    ),
    ("total", lambda p: p["total"]),
)


def breakdown_table(breakdown: dict[str, list[dict]], parts: dict, rows: tuple[str, ...]) -> list[str]:
    """``--breakdown``'s markdown: ms per env step by part (median over rounds) per RLlib row; SBX's train / rest."""
    names = [name for name in rows if name in breakdown]
    lines = [
        "Where an env step's time goes (ms per env step, median over rounds; each part the wall time of its calls, "
        "nested calls taken out of their caller's):",
        "",
        "| part | " + " | ".join(names) + (" | SBX SAC (JAX) |" if SBX in rows else " |"),
        "|---|" + "---:|" * (len(names) + (SBX in rows)),
    ]
    for label, derive in EXCLUSIVE_PARTS:
        cells = []
        for name in names:
            values = [derive(p) for p in breakdown[name]]
            cells.append("–" if values[0] is None else f"{statistics.median(values):.2f}")
        if SBX in rows:
            update = statistics.median(u for _, u in parts[SBX])
            loop = statistics.median(e for e, _ in parts[SBX])
            sbx = {
                "env runner sample": loop,
                "JAX: jitted program, host copies in, device_get out": update,
                "total": update + loop,
            }
            cells.append(f"{sbx[label]:.2f}" if label in sbx else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if SBX in rows:
        lines += [
            "",
            "SBX's column: its `train` (sampling included) under the JAX line and the rest of its env step "
            "(policy, env.step, buffer add, bookkeeping) under the EnvRunner's.",
        ]
    return lines


def report(
    args,
    rows: tuple[str, ...],
    rates: dict,
    parts: dict,
    threads: dict,
    sbx_versions: str | None,
    breakdown: dict | None = None,
) -> str:
    """The section's text: settings, the verdict against the goals, the table, the per-round A/B ratios."""
    import stable_baselines3

    def ratio(a: str, b: str) -> float:
        return statistics.median(x / y for x, y in zip(rates[a], rates[b]))

    def met(value: float, goal: float) -> str:
        return f"{value:.2f} — goal >= {goal} {'met' if value >= goal else 'NOT met'}"

    verdict = (
        f"fast path (uniform) / bare torch = {met(ratio(UNIFORM, BARE), GOAL_BARE)}; "
        f"fast path (uniform) / SB3 = {met(ratio(UNIFORM, SB3), GOAL_SB3)}"
    )
    if SBX in rows:
        verdict += f"; fast path (uniform) / SBX = {met(ratio(UNIFORM, SBX), GOAL_SBX)}"
        if PRIORITIZED in rows:
            verdict += f"; fast path (prioritized) / SBX = {met(ratio(PRIORITIZED, SBX), GOAL_SBX_PRIORITIZED)}"
        if JAX_UNIFORM in rows:
            verdict += f"; JAX update (uniform) / SBX = {met(ratio(JAX_UNIFORM, SBX), GOAL_SBX)}"
        if JAX_PRIORITIZED in rows:
            verdict += f"; JAX update (prioritized) / SBX = {met(ratio(JAX_PRIORITIZED, SBX), GOAL_SBX_PRIORITIZED)}"
        for name in (JAX_TORCH_THREADS, JAX_PASSIVE):
            if name in rows:
                verdict += f"; {name.removeprefix('fast path, uniform, ')} / SBX = {met(ratio(name, SBX), GOAL_SBX)}"
    print(verdict)
    sbx_columns = SBX in rows
    body = [
        f"{ENV}, one env, batch 256, 2 x 256 ReLU nets, one update per env step, learning from step {LEARNING_STARTS}; "
        f"{args.rounds} interleaved rounds of {args.steps} timed env steps per row after a warm-up, each a "
        "fresh process; "
        f"Stable-Baselines3 {stable_baselines3.__version__}"
        + (f", {sbx_versions} from {os.path.relpath(SBX_VENV, ROOT)}" if sbx_versions else "")
        + f"; {threads_text(threads)}{' (--threads)' if args.threads else ' (torch default)'}"
        + (" (SBX: XLA's own threads)" if sbx_columns else "")
        + ". Ratios are medians of per-round ratios (runs made side by side). "
        "Per env step, median over rounds: the update (replay sampling + gradient step) and the rest (env "
        "loop, bookkeeping).",
        "",
        f"**{verdict}.**",
        "",
        "| row | median env steps/s | vs bare torch | vs SB3 |"
        + (" vs SBX |" if sbx_columns else "")
        + " update ms | env loop ms | per round |",
        "|---|---:|---:|---:|" + ("---:|" if sbx_columns else "") + "---:|---:|---|",
        *[
            f"| {name} | {statistics.median(rates[name]):.1f} | {ratio(name, BARE):.2f} | {ratio(name, SB3):.2f} | "
            + (f"{ratio(name, SBX):.2f} | " if sbx_columns else "")
            + f"{statistics.median(u for _, u in parts[name]):.2f} | "
            f"{statistics.median(e for e, _ in parts[name]):.2f} | "
            f"{', '.join(f'{r:.1f}' for r in rates[name])} |"
            for name in rows
        ],
        "",
        " ".join(
            f"{label}, per round: {', '.join(f'{x / y:.3f}' for x, y in zip(rates[a], rates[b]))} (median "
            f"{ratio(a, b):.3f})."
            for label, a, b in (
                ("Lean / RLlib EnvRunner (uniform replay)", UNIFORM, RLLIB_RUNNER),
                ("Prioritized / uniform", PRIORITIZED, UNIFORM),
                ("Freed memory kept / glibc allocator defaults (uniform)", UNIFORM, GLIBC),
                (f"gemm='auto' ({auto_gemm_text()}) / torch's BLAS GEMMs (uniform)", UNIFORM, BLAS),
                ("Compiled / eager update (uniform)", COMPILED, UNIFORM),
                ("JAX / torch eager update (uniform)", JAX_UNIFORM, UNIFORM),
                ("JAX / torch eager update (prioritized)", JAX_PRIORITIZED, PRIORITIZED),
                (
                    "JAX (1 torch thread, the default) / JAX with torch's threads (uniform)",
                    JAX_UNIFORM,
                    JAX_TORCH_THREADS,
                ),
                ("JAX with torch's threads, passive OpenMP / without (uniform)", JAX_PASSIVE, JAX_TORCH_THREADS),
            )
            if a in rows and b in rows
        ),
    ]
    if breakdown:
        table = breakdown_table(breakdown, parts, rows)
        print("\n".join(table))
        body += ["", *table]
    return "\n".join(body)


def main() -> int:
    parser = round_parser(__doc__.split("\n\n")[0], rounds=4, steps=1000)
    parser.add_argument(
        "--threads", type=int, help="torch intra-op threads in every torch row (default: torch's own; SBX keeps XLA's)"
    )
    parser.add_argument(
        "--env-loop",
        action="store_true",
        help="the fast path's env loop alone, one env step per sample() call vs --steps per call (own section)",
    )
    parser.add_argument(
        "--ab",
        action="store_true",
        help="the lean EnvRunner and one-batch update vs RLlib's, switched inside one process (own section)",
    )
    parser.add_argument(
        "--setup-sbx", action="store_true", help=f"make the bench-only virtualenv of the SBX row ({SBX_VENV}) and exit"
    )
    parser.add_argument("--no-sbx", action="store_true", help="leave the SBX row out (no .venv-sbx needed)")
    parser.add_argument(
        "--rows",
        nargs="+",
        choices=ROWS,
        metavar="ROW",
        help=f"measure only these rows (plus {', '.join(REQUIRED)}, every ratio's denominators; SBX unless "
        f"--no-sbx); default: all of {', '.join(ROWS)}",
    )
    parser.add_argument(
        "--breakdown",
        action="store_true",
        help="also time each part of the fast-path rows' env step (sampling, buffer, Learner wrapper, the gradient "
        "step, the JAX call, weight sync) and add that table (own section)",
    )
    parser.add_argument("--row", choices=ROWS, help=argparse.SUPPRESS)  # child mode: one measurement
    args = parser.parse_args()
    if args.setup_sbx:
        return setup_sbx()
    if args.rounds < 1 or args.steps < 1:
        parser.error(f"--rounds {args.rounds} / --steps {args.steps}: both must be >= 1")
    if args.threads is not None and args.threads < 1:
        parser.error(f"--threads {args.threads}: must be >= 1")
    if args.ab:
        return in_process_ab(args)
    if args.env_loop:
        return env_loop(args)
    if args.row:
        print(json.dumps(measure(args.row, args.steps, args.threads, args.breakdown)))
        return 0
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        parser.error(
            "Stable-Baselines3 is not installed: pip install 'stable-baselines3>=2.4' (a bench-only dependency)"
        )
    chosen = set(ROWS if not args.rows else (*args.rows, *REQUIRED, SBX))
    rows = tuple(name for name in ROWS if name in chosen and not (args.no_sbx and name == SBX))
    if SBX in rows and not os.path.isfile(sbx_python()):
        parser.error(
            f"the SBX row runs in {SBX_VENV}, which does not exist: python bench/throughput_vs_sb3.py --setup-sbx "
            "(or --no-sbx)"
        )

    rates, parts, threads, sbx_versions, breakdown = run_rounds(args, rows)
    body = report(args, rows, rates, parts, threads, sbx_versions, breakdown)
    if args.no_write:  # "print only": the whole report, as it would have been written
        print(body)
    else:
        # A subset (--rows) gets a section of its own: it never replaces the full suite's record.
        write_section(
            "throughput vs Stable-Baselines3"
            + (f", {args.threads} thread(s)" if args.threads else "")
            + (f": {', '.join(args.rows)}" if args.rows else "")
            + (" (per-part breakdown)" if args.breakdown else ""),
            body,
            notes=args.note,
            threads=args.threads,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
