"""One measurement of SBX's SAC (Stable-Baselines3 in JAX) for bench/throughput_vs_sb3.py, in SBX's own virtualenv.

    .venv-sbx/bin/python bench/sbx_sac.py --steps 1000        # prints one JSON line
    .venv-sbx/bin/python bench/sbx_sac.py --matmul 400        # JAX's 256^3 product (bench/update_step.py --part gemm)

SBX needs JAX, which the package never depends on: ``python bench/throughput_vs_sb3.py --setup-sbx`` makes the
bench-only virtualenv ``.venv-sbx`` (CPU torch 2.13.0 first -- SB3, which SBX builds on, asks for torch -- then
``sbx-rl``, ``jax``, ``gymnasium[mujoco]``). This file imports nothing of rllib_moeguide.

Settings: those of every row of bench/throughput_vs_sb3.py -- Hopper-v5, one env, batch 256, 2 x 256 ReLU actor and
twin critics, Adam lr 3e-4, tau 0.005, gamma 0.99, automatic entropy, one gradient update per env step (train_freq
1, gradient_steps 1), uniform replay of 100k, learning from step 256. After a warm-up past learning start,
``--steps`` env steps are timed; ``collect_rollouts`` (policy forward, env.step, buffer add) and ``train`` (replay
sampling and the jitted update; JAX dispatches asynchronously, so each call waits for its results before its time is
taken) are timed apart: where SBX spends each env step.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

ENV = "Hopper-v5"
LEARNING_STARTS = 256  # bench/throughput.py's (bench/throughput_vs_sb3.py checks ENV and this agree)
#: the arguments of both SAC rows (this one and bench/throughput_vs_sb3.py's SB3 row), besides env, device and seed
SAC_KWARGS = dict(
    learning_rate=3e-4,
    buffer_size=100_000,
    learning_starts=LEARNING_STARTS,
    batch_size=256,
    tau=0.005,
    gamma=0.99,
    train_freq=1,
    gradient_steps=1,
    ent_coef="auto",
    policy_kwargs=dict(net_arch=[256, 256]),
)


def _timed(function, total: dict, key: str, sync=None):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        if sync is not None:
            sync()
        total[key] += time.perf_counter() - start
        return result

    return wrapper


def measure(steps: int, seed: int = 0) -> dict:
    import gymnasium as gym
    import jax
    import sbx
    from sbx import SAC

    model = SAC("MlpPolicy", gym.make(ENV), **SAC_KWARGS, seed=seed, verbose=0)
    parts = {"collect": 0.0, "train": 0.0}
    model.collect_rollouts = _timed(model.collect_rollouts, parts, "collect")
    model.train = _timed(model.train, parts, "train", sync=lambda: jax.block_until_ready(model.policy.qf_state.params))
    model.learn(total_timesteps=LEARNING_STARTS + 100, progress_bar=False)  # warm-up: past learning start, jit compiled
    parts.update(collect=0.0, train=0.0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
    elapsed = time.perf_counter() - start
    return {
        "steps_per_s": steps / elapsed,
        "env_loop_ms": 1e3 * parts["collect"] / steps,
        "update_ms": 1e3 * parts["train"] / steps,
        "sbx": sbx.__version__,
        "jax": jax.__version__,
        "devices": [str(d) for d in jax.devices()],
    }


CHAIN = 50  # products per executable in --matmul's chained form


def matmul(calls: int, rounds: int = 5) -> dict:
    """JAX's 256 x 256 x 256 float32 product on this CPU (XLA's own threads): µs per product as one jitted call each,
    and as ``CHAIN`` products chained inside one executable (no dispatch between them); the median of ``rounds``."""
    import jax
    import jax.numpy as jnp

    key = jax.random.PRNGKey(0)
    a, b = jax.random.normal(key, (256, 256), jnp.float32), jax.random.normal(key, (256, 256), jnp.float32)
    single = jax.jit(lambda a, b: a @ b)
    chained = jax.jit(lambda a, b: jax.lax.fori_loop(0, CHAIN, lambda i, x: (x @ b) * 0.01, a))
    out = {}
    for name, function, per_call in (("single_us", single, 1), ("chained_us", chained, CHAIN)):
        function(a, b).block_until_ready()  # compiles
        n = max(1, calls // per_call)
        times = []
        for _ in range(rounds):
            start = time.perf_counter()
            for _ in range(n):
                result = function(a, b)
            result.block_until_ready()
            times.append((time.perf_counter() - start) / (n * per_call))
        out[name] = 1e6 * sorted(times)[rounds // 2]
    return {**out, "jax": jax.__version__, "devices": [str(d) for d in jax.devices()]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="timed env steps after the warm-up")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--matmul", type=int, metavar="CALLS", help="instead: time JAX's 256^3 float32 product (CALLS products a round)"
    )
    args = parser.parse_args()
    if args.steps < 1 or (args.matmul is not None and args.matmul < 1):
        parser.error(f"--steps {args.steps} / --matmul {args.matmul}: must be >= 1")
    try:
        result = matmul(args.matmul) if args.matmul else measure(args.steps, args.seed)
    except ImportError as err:
        sys.stderr.write(
            f"bench/sbx_sac.py needs SBX and JAX ({err}); make their virtualenv with "
            "`python bench/throughput_vs_sb3.py --setup-sbx` and run this with "
            f"{os.path.join('.venv-sbx', 'bin', 'python')}\n"
        )
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
