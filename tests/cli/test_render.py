"""`python -m rllib_moeguide.tools.render`: videos of demonstrations and trained checkpoints (real MuJoCo
rendering, off-screen)."""

import json
import os

import pytest

from .forked import run_forked

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LEGACY = os.path.join(
    ROOT, "tests", "data", "legacy", "checkpoint"
)  # a tiny trained Swimmer checkpoint (100-step episodes)


def render(*args, timeout=600):
    return run_forked("-m", "rllib_moeguide.tools.render", *args, timeout=timeout, cwd=ROOT)


def frames_of(path):
    import imageio.v2 as imageio

    return imageio.mimread(path)


def test_a_shipped_demonstration_plays_back(tmp_path):
    out = tmp_path / "demo.gif"
    proc = render("shipped:Swimmer-v5", "--out", str(out), "--steps", "5", "--size", "64", "48")
    assert proc.returncode == 0, proc.stderr
    frames = frames_of(out)
    assert len(frames) == 5 and frames[0].shape == (48, 64, 3)
    # Five steps shown; the return and length are the recorded episode's (the whole of it).
    assert "return 346.2 (recorded), length 1000, 5 frames" in proc.stdout
    # The body moves: playback writes each recorded state (and the integrated root position) into the simulator.
    assert abs(frames[0].astype(int) - frames[-1].astype(int)).sum() > 0


def test_a_trained_checkpoint_renders_with_its_return(tmp_path):
    out = tmp_path / "policy.gif"
    proc = render(LEGACY, "--out", str(out), "--steps", "4", "--size", "64", "48", "--episodes", "2", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    assert "rolling out (mean action)" in proc.stdout and "on Swimmer-v5" in proc.stdout
    assert "episode 1 (seed 3): return" in proc.stdout and "episode 2 (seed 4): return" in proc.stdout
    assert "R_sim collected" in proc.stdout  # the checkpoint carries its similarity model
    assert len(frames_of(out)) == 2 * 5  # per episode: the reset frame and one per step shown
    # The episodes ran on past the frames shown, to the trained env's 100-step limit: whole-episode returns.
    assert proc.stdout.count(", length 100, R_sim collected") == 2, proc.stdout


def test_compare_puts_sources_side_by_side_with_labels(tmp_path):
    out = tmp_path / "compare.gif"
    proc = render(
        "--compare",
        f"policy={LEGACY}",
        "demonstration=shipped:Swimmer-v5",
        "--out",
        str(out),
        "--steps",
        "3",
        "--size",
        "64",
        "48",
    )
    assert proc.returncode == 0, proc.stderr
    frames = frames_of(out)
    assert len(frames) == 4 and frames[0].shape == (48, 128, 3)  # the longer column (4 frames); two 64-wide columns
    assert "policy: rolling out" in proc.stdout and "demonstration: playing back" in proc.stdout


def test_mp4_without_the_ffmpeg_plugin_writes_a_gif_and_says_so(tmp_path):
    pytest.importorskip("imageio")
    try:
        import imageio_ffmpeg  # noqa: F401

        pytest.skip("imageio-ffmpeg is installed: MP4 is written")
    except ImportError:
        pass
    proc = render("shipped:Swimmer-v5", "--out", str(tmp_path / "demo.mp4"), "--steps", "2", "--size", "32", "32")
    assert proc.returncode == 0, proc.stderr
    assert "pip install imageio-ffmpeg" in proc.stdout and len(frames_of(tmp_path / "demo.gif")) == 2


def test_clear_errors(tmp_path):
    trial = tmp_path / "trial"
    trial.mkdir()
    (trial / "params.json").write_text(json.dumps({"trial": {"sections": {"environment": {"env": "Swimmer-v5"}}}}))
    proc = render(str(trial), "--out", str(tmp_path / "x.gif"))
    assert (
        proc.returncode == 2
        and "a trial directory without checkpoints (checkpoint_*): nothing trained to render" in proc.stderr
    )
    proc = render(LEGACY, "--env", "rllib_moeguide/GridWorld-v0", "--out", str(tmp_path / "x.gif"))
    assert (
        proc.returncode == 2
        and "env 'rllib_moeguide/GridWorld-v0' cannot be made with render_mode='rgb_array'" in proc.stderr
    )
    assert "it cannot render RGB frames" in proc.stderr
    proc = render("shipped:rllib_moeguide/PointMaze_UMaze-v0", "--out", str(tmp_path / "x.gif"))
    assert (
        proc.returncode == 2
        and "this demonstration cannot be played back in 'rllib_moeguide/PointMaze_UMaze-v0'" in proc.stderr
    )
    proc = render("/no/such/thing", "--out", str(tmp_path / "x.gif"))
    assert proc.returncode == 2 and "no such trial directory, checkpoint or demonstration file" in proc.stderr
    proc = render("shipped:Swimmer-v5", "--out", str(tmp_path / "x.avi"))
    assert proc.returncode == 2 and "the extension must be .gif or .mp4" in proc.stderr
    proc = render("--compare", LEGACY, "--out", str(tmp_path / "x.gif"))
    assert proc.returncode == 2 and "--compare takes two or three sources, got 1" in proc.stderr
    assert not (tmp_path / "x.gif").exists()


def test_no_working_gl_backend_is_a_clear_error(tmp_path, monkeypatch):
    from rllib_moeguide.tools import render as tool

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(tool, "GL_BACKENDS", ("nonexistent-backend",))
    with pytest.raises(
        tool.RenderError, match=r"no off-screen OpenGL backend works for MuJoCo here: tried nonexistent-backend \("
    ):
        tool.choose_gl_backend()
