"""What a trained Swimmer policy does: swim, hold a pose, or wiggle in place (the diagnosis of 'posing').

    python bench/behaviour.py SWEEP_DIR [--episodes 1] [--spread 2.0] [--no-write] [--note TEXT]

For every trial of a finished (or running) sweep, the newest checkpoint's policy is rolled out
deterministically (the RLModule's inference action) for ``--episodes`` episodes of its env, and
the episode is described by what separates the behaviours:

* ``return``: the env's own return (Swimmer: forward progress);
* ``vx``: mean forward velocity of the body (observation feature 3);
* ``joint swing``: std over the episode of the two joint angles (features 1, 2; a held pose: ~0);
* ``regions / 25 steps``: distinct SimHash regions (16 bits, hyperplane offsets ``--spread``:
  the novelty default; 0 = planes through the demonstrations' mean, as before 2026-12-16
  10:00) among each 25-step window, averaged (a pose: 1; the expert's gait: bench/novelty.py);
* ``R_sim / step``: the trial's similarity reward (from the checkpoint) of the visited states.

Label: ``swims`` if the return is at least half the shipped demonstration's (346 / 2), ``poses``
if the joint swing is below 0.05 rad, else ``wiggles``. Writes the table to bench/RESULTS.md
(section ``behaviour (<sweep name>)``).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, checkpoint_config_state, newest_checkpoint, write_section  # noqa: E402


def _describe(checkpoint: str, episodes: int, demo_return: float, spread: float) -> dict:
    import gymnasium as gym
    import torch
    from ray.rllib.core.rl_module.rl_module import RLModule

    from rllib_moeguide.intrinsic import RegionCounts, SimilarityReward

    config_state = checkpoint_config_state(checkpoint)
    env_id = config_state.get("_pretrain_base_env") or config_state["env"]
    similarity = (
        SimilarityReward.from_state(config_state["_similarity_state"])
        if config_state.get("_similarity_state")
        else None
    )
    module = RLModule.from_checkpoint(
        os.path.join(os.path.abspath(checkpoint), "learner_group", "learner", "rl_module", "default_policy")
    )
    env = gym.make(env_id)
    rows = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        states, total, done = [obs], 0.0, False
        while not done:
            with torch.no_grad():
                out = module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)[None]})
            logits = out["action_dist_inputs"][0].numpy()
            action = np.tanh(logits[: env.action_space.shape[0]])  # the squashed Gaussian's mean
            low, high = env.action_space.low, env.action_space.high
            obs, reward, terminated, truncated, _ = env.step(low + (action + 1.0) * 0.5 * (high - low))
            total += float(reward)
            states.append(obs)
            done = terminated or truncated
        states = np.asarray(states)
        if similarity is not None:
            regions = RegionCounts(
                states.shape[1],
                bits=16,
                mean=similarity.model.normalizer.mean.numpy(),
                std=similarity.model.normalizer.std.numpy(),
                seed=0,
                spread=spread,
            )
            keys = regions.keys(states)
            per_window = np.mean([len(set(keys[i : i + 25].tolist())) for i in range(0, len(keys) - 24, 25)])
            r_sim = float(np.mean(similarity(states[1:].astype(np.float32))))
        else:
            per_window, r_sim = float("nan"), float("nan")
        swing = float(states[:, 1:3].std(axis=0).mean())
        label = "swims" if total >= demo_return / 2 else "poses" if swing < 0.05 else "wiggles"
        rows.append(
            {
                "return": total,
                "vx": float(states[:, 3].mean()),
                "swing": swing,
                "regions": per_window,
                "r_sim": r_sim,
                "label": label,
            }
        )
    return (
        rows[0]
        if episodes == 1
        else {
            k: (np.mean([r[k] for r in rows]) if k != "label" else "/".join(r["label"] for r in rows)) for k in rows[0]
        }
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", help="a sweep's directory (OUTPUT/NAME)")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument(
        "--spread", type=float, default=2.0, help="hyperplane offsets of the regions column (0: through the mean)"
    )
    parser.add_argument("--no-write", action="store_true")
    add_note_option(parser)
    args = parser.parse_args()

    from rllib_moeguide.demos import read_provenance

    demo_return = float((read_provenance("shipped:Swimmer-v5") or {}).get("return_mean", 346.2))
    lines = [
        "| trial | checkpoint | return | vx (mean) | joint swing (rad) | regions / 25 steps | R_sim / step | "
        "behaviour |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for trial_dir in sorted(d for d in glob.glob(os.path.join(args.sweep, "*")) if os.path.isdir(d)):
        checkpoint = newest_checkpoint(trial_dir)
        if checkpoint is None:
            continue
        row = _describe(checkpoint, args.episodes, demo_return, args.spread)
        name = os.path.basename(trial_dir).split("_", 2)[-1]
        lines.append(
            f"| {name} | {os.path.basename(checkpoint)} | {row['return']:.1f} | {row['vx']:.3f} | {row['swing']:.3f} | "
            f"{row['regions']:.1f} | {row['r_sim']:.3f} | {row['label']} |"
        )
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    if not args.no_write:
        body = (
            f"Sweep `{os.path.basename(os.path.normpath(args.sweep))}`: each trial's newest checkpoint, its "
            "policy's deterministic "
            f"action, {args.episodes} episode(s) (env seed 1000+); regions with hyperplane offsets "
            f"+-{args.spread:g}. Labels: swims = return >= {demo_return / 2:.0f} (half the shipped "
            "demonstration's), poses = joint swing < 0.05 rad, else wiggles.\n\n" + table
        )
        write_section(f"behaviour ({os.path.basename(os.path.normpath(args.sweep))})", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
