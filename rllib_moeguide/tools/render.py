"""Watch an agent or a demonstration: ``python -m rllib_moeguide.tools.render SOURCE --out FILE.gif``.

    python -m rllib_moeguide.tools.render results/repro_swimmer/<trial> --out swimmer.gif
    python -m rllib_moeguide.tools.render shipped:Swimmer-v5 --out demo.gif --steps 300
    python -m rllib_moeguide.tools.render --compare ER=results/x/<er trial> MoE-GUIDE=results/x/<moe trial> \\
        demonstration=shipped:Swimmer-v5 --out compare.gif --steps 400

SOURCE is one of

* a **trial directory** of a sweep (``OUTPUT/NAME/<trial>``: its last checkpoint; the env and
  env_config from its ``params.json``),
* an **algorithm checkpoint** of this plugin (``algo.save_to_path``; the env from its config) or an
  RLModule checkpoint (then ``--env`` is needed),
* a **demonstration** (``shipped:<env>[@tier]`` or a demo file): played back by writing the recorded
  states into the simulator (:class:`~rllib_moeguide.envs.playback.DemoPlayback`; MuJoCo envs only).

A policy acts with its mean action by default (``--sample`` draws from it); each episode is
reset with ``--seed + i``. ``--steps N`` shows the first N steps of each episode; the episode
still runs to its end (its time limit), so every return printed and drawn is a whole episode's --
an agent's beside the demonstration's recorded one. Printed per source and episode: return,
length and, for checkpoints that carry a similarity model, the R_sim collected (Σ g(L(s')) over
the episode, before β and novelty). ``--compare`` puts two or three sources side by side at the same seed, each labelled
with its name and episode return. Output: a GIF, or an MP4 where imageio's ffmpeg plugin is
installed (``pip install imageio-ffmpeg``; without it, a message and the GIF beside). Headless:
``MUJOCO_GL`` is set to the first off-screen backend that works (egl, osmesa) when unset.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import pickle
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rllib_moeguide.log import quiet_mujoco
from rllib_moeguide.rllib.damaged import DamagedCheckpointError, newest_usable_checkpoint
from rllib_moeguide.tools.video import Episode, compose, write_video

__all__ = [
    "main",
    "Source",
    "resolve_source",
    "render_source",
    "choose_gl_backend",
    "RenderError",
    "Episode",
    "compose",
    "write_video",
]

#: Off-screen MuJoCo backends, in the order tried when ``MUJOCO_GL`` is unset.
GL_BACKENDS = ("egl", "osmesa")
_PROBE = (
    "import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>'); "
    "r = mujoco.Renderer(m, 16, 16); r.update_scene(mujoco.MjData(m)); r.render()"
)


class RenderError(ValueError):
    """A source that cannot be rendered; the message names it and what is allowed."""


def choose_gl_backend() -> str:
    """``MUJOCO_GL`` if set, else the first of :data:`GL_BACKENDS` that renders a frame (each tried in a subprocess:
    MuJoCo picks its backend once per process). Sets ``MUJOCO_GL`` and returns it.

    Raises:
        RenderError: no backend works (naming each one tried and its error).
    """
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    tried = []
    for backend in GL_BACKENDS:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env={**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend},
            capture_output=True,
            text=True,
            timeout=120,
        )
        if proc.returncode == 0:
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        tried.append(f"{backend} ({last})")
    raise RenderError(
        f"no off-screen OpenGL backend works for MuJoCo here: tried {'; '.join(tried)}. Install EGL (libegl1, "
        "Mesa) or OSMesa, or set MUJOCO_GL to a backend that works (e.g. glfw with a display)"
    )


@dataclass
class Source:
    """What to render: a policy checkpoint or a demonstration, on an env."""

    spec: str
    label: str
    kind: str  # "policy" or "demo"
    env: str | None = None
    env_config: dict = field(default_factory=dict)
    checkpoint: str | None = None  # policy: the checkpoint directory
    similarity: object = None  # policy: SimilarityReward of the checkpoint, if it carries one
    demos: object = None  # demo: Demonstrations
    demo_returns: list | None = None  # demo: the recorded returns (provenance), if known


def _last_checkpoint(trial_dir: str) -> str:
    """The trial's newest checkpoint that reads back (a damaged newer one is skipped, with a warning)."""
    try:
        found = newest_usable_checkpoint(trial_dir)
    except DamagedCheckpointError as err:
        raise RenderError(str(err)) from None
    if found is None:
        raise RenderError(
            f"{trial_dir!r}: a trial directory without checkpoints (checkpoint_*): nothing trained to render; "
            "sweeps checkpoint every checkpoint_every iterations and at the end"
        )
    return found


def _env_of_checkpoint(checkpoint: str) -> tuple[str | None, dict]:
    """The env and env_config the algorithm of ``checkpoint`` trained on (its pickled config), or (None, {})."""
    path = os.path.join(checkpoint, "class_and_ctor_args.pkl")
    if not os.path.isfile(path):
        return None, {}
    with open(path, "rb") as handle:
        ctor = pickle.load(handle)
    args = ctor.get("ctor_args_and_kwargs", ((), {}))[0]
    config = args[0] if args and isinstance(args[0], dict) else {}
    env = config.get("_pretrain_base_env") or config.get("env")
    return (env if isinstance(env, str) else None), dict(config.get("env_config") or {})


def _similarity_of_checkpoint(checkpoint: str):
    path = os.path.join(checkpoint, "algorithm_state.pkl")
    if not os.path.isfile(path):
        return None
    with open(path, "rb") as handle:
        state = pickle.load(handle)
    saved = (state.get("moe_guide") or {}).get("similarity")
    if saved is None:
        return None
    from rllib_moeguide.intrinsic import SimilarityReward

    return SimilarityReward.from_state(saved)


def resolve_source(spec: str, label: str | None = None, env: str | None = None) -> Source:
    """A :class:`Source` for a trial directory, a checkpoint or a demonstration spec (see the module docs).

    Raises:
        RenderError: the path holds nothing renderable (naming what was expected).
    """
    label = label or os.path.basename(os.path.normpath(spec))
    if os.path.isdir(spec):
        if os.path.isfile(os.path.join(spec, "params.json")) or glob.glob(os.path.join(spec, "checkpoint_*")):
            checkpoint = _last_checkpoint(spec)
            trial_env, env_config = _env_of_checkpoint(checkpoint)
            params = os.path.join(spec, "params.json")
            if os.path.isfile(params):
                with open(params) as handle:
                    environment = (json.load(handle).get("trial") or {}).get("sections", {}).get("environment", {})
                trial_env, env_config = (
                    environment.get("env", trial_env),
                    dict(environment.get("env_config") or env_config),
                )
        elif os.path.isdir(os.path.join(spec, "learner_group")) or os.path.isfile(
            os.path.join(spec, "module_state.pkl")
        ):
            checkpoint = spec
            trial_env, env_config = _env_of_checkpoint(spec)
        else:
            raise RenderError(
                f"{spec!r}: not a trial directory (params.json, checkpoint_*), an algorithm checkpoint "
                "(learner_group/) "
                "or an RLModule checkpoint (module_state.pkl)"
            )
        env = env or trial_env
        if env is None:
            raise RenderError(f"{spec!r}: the checkpoint does not say which env it trained on: give --env")
        return Source(
            spec,
            label,
            "policy",
            env,
            env_config,
            checkpoint=checkpoint,
            similarity=_similarity_of_checkpoint(checkpoint),
        )
    from rllib_moeguide.demos import load_demos
    from rllib_moeguide.demos.io import DemoFormatError, read_provenance

    if not spec.startswith(("shipped:", "minari:")) and not os.path.exists(spec):
        raise RenderError(f"{spec!r}: no such trial directory, checkpoint or demonstration file")
    try:
        demos = load_demos(spec)
    except FileNotFoundError:
        raise RenderError(f"{spec!r}: no such trial directory, checkpoint or demonstration file") from None
    except (DemoFormatError, ValueError) as err:
        raise RenderError(f"{spec!r}: {err}") from None
    record = read_provenance(spec) or {}
    if spec.startswith("shipped:"):
        env = env or spec.split(":", 1)[1].split("@")[0]
    env = env or record.get("env")
    if env is None:
        raise RenderError(f"{spec!r}: a demonstration file without provenance (<file>.json): give --env")
    returns = record.get("returns") if isinstance(record.get("returns"), list) else None
    return Source(spec, label, "demo", env, {}, demos=demos, demo_returns=returns)


def render_source(
    source: Source, *, episodes: int, steps: int | None, seed: int, size: tuple[int, int], deterministic: bool
) -> list[Episode]:
    """Roll out (or play back) ``episodes`` episodes of ``source``, rendering at most ``steps`` steps of each
    (the episode runs to its end).

    Raises:
        RenderError: the env cannot render, or the demonstration cannot be played back.
    """
    import gymnasium as gym

    import rllib_moeguide.envs  # noqa: F401  (registers the package's env ids)

    width, height = size
    try:
        try:
            env = gym.make(source.env, render_mode="rgb_array", width=width, height=height, **source.env_config)
        except TypeError:  # an env that takes no width/height (not a MuJoCo env)
            env = gym.make(source.env, render_mode="rgb_array", **source.env_config)
    except Exception as err:  # noqa: BLE001 - the env's own constructor: named, with what was asked of it
        raise RenderError(
            f"{source.spec!r}: env {source.env!r} cannot be made with render_mode='rgb_array' "
            f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}): it cannot render RGB frames"
        ) from None
    modes = list(env.metadata.get("render_modes") or [])
    if "rgb_array" not in modes:
        env.close()
        raise RenderError(
            f"{source.spec!r}: env {source.env!r} cannot render RGB frames (its render modes: {modes}); "
            "the MuJoCo envs and the point mazes can"
        )
    try:
        if source.kind == "demo":
            return _play_demo(env, source, episodes, steps)
        return _roll_out(env, source, episodes, steps, seed, deterministic)
    finally:
        env.close()


def _frame(env, source: Source):
    try:
        frame = env.render()
    except Exception as err:  # noqa: BLE001 - the renderer's own error, named
        raise RenderError(
            f"{source.spec!r}: env {source.env!r} failed to render a frame ({type(err).__name__}: {err}); "
            f"MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}"
        ) from None
    if frame is None or np.asarray(frame).ndim != 3:
        raise RenderError(
            f"{source.spec!r}: env {source.env!r} cannot render RGB frames (render_mode='rgb_array' gave "
            f"{type(frame).__name__})"
        )
    return np.asarray(frame, dtype=np.uint8)


def _play_demo(env, source: Source, episodes: int, steps: int | None) -> list[Episode]:
    from rllib_moeguide.envs.playback import DemoPlayback

    try:
        playback = DemoPlayback(env)
    except ValueError as err:
        raise RenderError(
            f"{source.spec!r}: this demonstration cannot be played back in {source.env!r}: {err} "
            "(playback writes recorded states into a MuJoCo simulator)"
        ) from None
    out = []
    for i in range(min(episodes, source.demos.num_episodes)):
        states = source.demos.episode(i)
        frames = [_frame(env, source) for _ in playback.play(states[:steps])]
        ret = float(source.demo_returns[i]) if source.demo_returns and i < len(source.demo_returns) else None
        out.append(Episode(frames, ret, len(states), None))  # the recorded episode's return and length
    return out


def _roll_out(env, source: Source, episodes: int, steps: int | None, seed: int, deterministic: bool) -> list[Episode]:
    from rllib_moeguide.demos.policy import CheckpointPolicy

    try:
        policy = CheckpointPolicy(source.checkpoint, deterministic=deterministic)
    except FileNotFoundError as err:
        raise RenderError(str(err)) from None
    out = []
    for i in range(episodes):
        policy.seed(seed + i)
        obs, _ = env.reset(seed=seed + i)
        try:
            policy.reset(env)
        except ValueError as err:
            raise RenderError(str(err)) from None
        frames, ret, r_sim, t = [_frame(env, source)], 0.0, 0.0, 0
        seen = [np.asarray(obs, np.float32)]  # the episode's states: a frame-stacked model pairs s_t with s_{t-k}
        done = False
        # Past the frames shown, the episode runs on unrendered to its end (a whole episode's return), but only
        # where the env has a time limit; without one it stops with the frames and says so.
        limit = None if steps is None or _time_limit(env) is not None else steps
        while not done and (limit is None or t < limit):
            obs, reward, terminated, truncated, _ = env.step(policy.act(obs))
            ret += float(reward)
            seen.append(np.asarray(obs, np.float32))
            similarity = source.similarity
            if similarity is not None and seen[-1].shape == (similarity.obs_dim,):
                previous = seen[max(len(seen) - 1 - similarity.frame_offset, 0)][None] if similarity.stacked else None
                r_sim += float(similarity(seen[-1][None], previous)[0])
            t += 1
            if steps is None or t <= steps:
                frames.append(_frame(env, source))
            done = terminated or truncated
        out.append(Episode(frames, ret, t, r_sim if source.similarity is not None else None, whole=done))
    return out


def _time_limit(env) -> int | None:
    """The env's episode step limit (its TimeLimit wrapper), or None if it has none."""
    spec = getattr(env, "spec", None)
    return getattr(spec, "max_episode_steps", None)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rllib_moeguide.tools.render",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "source", nargs="?", help="a trial directory, a checkpoint, or a demonstration (shipped:<env>, a demo file)"
    )
    parser.add_argument(
        "--compare", nargs="+", metavar="[LABEL=]SOURCE", help="two or three sources side by side (instead of SOURCE)"
    )
    parser.add_argument("--out", required=True, help="output file: .gif, or .mp4 (needs imageio-ffmpeg)")
    parser.add_argument(
        "--env",
        default=None,
        help="the env id, where the source does not say (RLModule checkpoints, demo files without provenance)",
    )
    parser.add_argument("--episodes", type=int, default=1, help="episodes per source")
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="show at most this many steps of each episode (default: all); the episode runs to its end for its return",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="episode i is reset with seed + i (the same for every source)"
    )
    parser.add_argument("--fps", type=int, default=30, help="frames per second of the video")
    parser.add_argument(
        "--size", type=int, nargs=2, default=(320, 240), metavar=("WIDTH", "HEIGHT"), help="frame size per source"
    )
    act = parser.add_mutually_exclusive_group()
    act.add_argument(
        "--deterministic",
        dest="deterministic",
        action="store_true",
        default=True,
        help="act with the policy's mean action (default)",
    )
    act.add_argument("--sample", dest="deterministic", action="store_false", help="sample actions from the policy")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    quiet_mujoco()  # MuJoCo's warnings through logging: no MUJOCO_LOG.TXT in the user's directory

    def fail(message: str) -> int:
        print(f"error: {message}", file=sys.stderr)
        return 2

    specs = args.compare if args.compare else ([args.source] if args.source else [])
    if not specs:
        return fail("give a SOURCE or --compare A B [C]")
    if args.compare and args.source:
        return fail("give either SOURCE or --compare, not both")
    if args.compare and not 2 <= len(args.compare) <= 3:
        return fail(f"--compare takes two or three sources, got {len(args.compare)}")
    if os.path.splitext(args.out)[1].lower() not in (".gif", ".mp4"):
        return fail(f"--out {args.out!r}: the extension must be .gif or .mp4")
    for name in ("episodes", "fps"):
        if getattr(args, name) < 1:
            return fail(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.steps is not None and args.steps < 1:
        return fail(f"--steps must be >= 1, got {args.steps}")
    if min(args.size) < 16 or max(args.size) > 2048:
        return fail(f"--size must be two numbers in [16, 2048], got {args.size[0]} {args.size[1]}")
    try:
        sources = []
        for spec in specs:
            label, _, path = (
                spec.rpartition("=") if args.compare and "=" in spec and not os.path.exists(spec) else ("", "", spec)
            )
            sources.append(resolve_source(path, label or None, env=args.env))
        backend = choose_gl_backend()
        columns = []
        for source in sources:
            what = (
                "playing back"
                if source.kind == "demo"
                else ("rolling out (mean action)" if args.deterministic else "rolling out (sampled actions)")
            )
            print(f"{source.label}: {what} {source.spec} on {source.env} (MUJOCO_GL={backend}) ...", flush=True)
            eps = render_source(
                source,
                episodes=args.episodes,
                steps=args.steps,
                seed=args.seed,
                size=tuple(args.size),
                deterministic=args.deterministic,
            )
            for j, ep in enumerate(eps):
                ret = (
                    "n/a"
                    if ep.ret is None
                    else f"{ep.ret:.1f}"
                    + (
                        " (recorded)"
                        if source.kind == "demo"
                        else ""
                        if ep.whole
                        else f" over the {ep.length} steps shown (the env has no time limit)"
                    )
                )
                r_sim = "" if ep.r_sim is None else f", R_sim collected {ep.r_sim:.1f}"
                print(
                    f"  episode {j + 1} (seed {args.seed + j}): return {ret}, length {ep.length}{r_sim}, "
                    f"{len(ep.frames)} frames"
                )
            columns.append((source.label, eps))
    except RenderError as err:
        return fail(str(err))
    frames = compose(columns)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    written = write_video(frames, args.out, args.fps)
    print(
        f"wrote {written}: {len(frames)} frames of {frames[0].shape[1]}x{frames[0].shape[0]} at {args.fps} fps "
        f"({os.path.getsize(written) / 1e6:.1f} MB)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
