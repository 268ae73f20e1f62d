"""The tools' command lines, each in a process of its own (forked from a pre-imported one, tests/cli/forked.py):
calibrate, landscape (inspect), gridworld (real rollouts and fits).

Each is run by its short name (``python -m rllib_moeguide.calibrate``), which must keep
working, except where a test names the ``tools.`` module on purpose.
"""

import json

from .forked import run_forked


def test_calibrate_writes_histogram_and_suggestion(tmp_path):
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--episodes",
        "2",
        "--num-experts",
        "1",
        "--bottleneck",
        "3",
        "--epochs",
        "300",
        "--out",
        str(tmp_path),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "suggested mapping" in proc.stdout and "l_min:" in proc.stdout
    assert (tmp_path / "histogram.png").stat().st_size > 10_000
    result = json.loads((tmp_path / "calibration.json").read_text())
    assert result["auc"] > 0.95 and result["l_min"] < result["l_max"]
    assert result["num_held_out"] == 800 and result["num_other"] == 2000
    assert "loss by feature" in proc.stdout and len(result["dominant_features"]) == 5
    assert sum(d["share"] for d in result["dominant_features"]) <= 1.0 + 1e-6
    swimmer = ["angle", "joint1", "joint2", "vx", "vy", "vangle", "vjoint1", "vjoint2"]
    assert all(d["name"] == swimmer[d["index"]] for d in result["dominant_features"])  # named, in the output too
    assert f"] {result['dominant_features'][0]['name']} " in proc.stdout
    # Probe states: Swimmer's mean pose and a do-nothing rollout are rewarded by these thresholds, and it says so.
    probes = {p["name"]: p for p in result["probes"]}
    assert set(probes) == {
        "demo mean state",
        "demo poses, velocities zeroed",
        "demo poses, velocities negated",
        "zero-action rollout",
    }
    assert probes["zero-action rollout"]["n"] == 1000 and result["episode_length"] == 1000
    assert result["demo_return_mean"] > 300  # from the shipped file's provenance
    assert probes["zero-action rollout"]["rewarded"] > 0.5 and "warning: zero-action rollout is rewarded" in proc.stdout
    assert "of the demonstrations' return of 346.2 per episode" in proc.stdout  # the share it pays, said
    assert (
        probes["zero-action rollout"]["pose_episode_r_sim_novelty"]
        < probes["zero-action rollout"]["pose_episode_r_sim"] / 10
    )


def test_calibrate_on_demonstrations_without_velocities(tmp_path):
    """--unobserved-features: the thresholds come from such data; no share of the loss is put on a feature
    nobody observed."""
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--episodes",
        "1",
        "--num-experts",
        "1",
        "--bottleneck",
        "2",
        "--epochs",
        "200",
        "--unobserved-features",
        "vx",
        "vy",
        "vangle",
        "vjoint1",
        "4",
        "--out",
        str(tmp_path),
        timeout=300,
    )
    assert (
        proc.returncode == 2
        and "--unobserved-features=['vx', 'vy', 'vangle', 'vjoint1', 4] names a feature twice" in proc.stderr
    )
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--episodes",
        "1",
        "--num-experts",
        "1",
        "--bottleneck",
        "2",
        "--epochs",
        "200",
        "--unobserved-features",
        "vx",
        "vy",
        "vangle",
        "vjoint1",
        "7",
        "--out",
        str(tmp_path),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "calibration.json").read_text())
    assert 0 < result["l_min"] < result["l_max"] and result["num_held_out"] == 800
    assert {d["name"] for d in result["dominant_features"]} == {"angle", "joint1", "joint2"}  # only what was observed
    assert abs(sum(d["share"] for d in result["dominant_features"]) - 1.0) < 1e-6
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--unobserved-fraction",
        "1.5",
        timeout=120,
    )
    assert proc.returncode == 2 and "--unobserved-fraction must be in [0, 1), got 1.5" in proc.stderr


def test_calibrate_warns_only_about_probes_that_pay_a_material_share_of_the_task(capsys):
    """Hopper's probes once raised two warnings for "up to ~0.0" and "~0.2 R_sim per 1000-step episode" against the
    demonstrations' 3388.7: rewarded, but holding them pays nothing that matters."""
    from rllib_moeguide.rewards import RewardMapping
    from rllib_moeguide.tools.calibrate import MATERIAL_SHARE, _print_probes

    def row(name, held):
        return {
            "name": name,
            "n": 100,
            "loss_p50": 0.5,
            "reward_mean": 0.01,
            "rewarded": 0.02,
            "pose_episode_r_sim": held,
            "pose_episode_r_sim_novelty": held / 10,
            "pose_episode_r_sim_recent": held / 5,
        }

    band = RewardMapping(0.01, 0.1, 5.0, 1.0)
    rows = [row("demo mean state", 0.0), row("zero-action rollout", 0.2), row("held pose", 500.0)]
    _print_probes(rows, band, 1000, 3388.7, 0.95)
    said = capsys.readouterr().out
    warnings = [line for line in said.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and warnings[0].startswith("warning: held pose is rewarded")
    assert "~500.0 R_sim per 1000-step episode, 15% of the demonstrations' return of 3388.7 per episode" in warnings[0]
    assert 0.2 < MATERIAL_SHARE * 3388.7 < 500
    # Without the demonstrations' return to compare with, a rewarded probe is warned about as before.
    _print_probes(rows[:1], band, 1000, None, 0.95)
    assert "warning: demo mean state is rewarded" in capsys.readouterr().out


def test_calibrate_warns_when_the_band_pays_the_motion_run_backwards_like_the_demonstrations(capsys):
    from rllib_moeguide.calibration import BACKWARDS_PROBE, DIRECTION_BLIND_SHARE
    from rllib_moeguide.rewards import RewardMapping
    from rllib_moeguide.tools.calibrate import _print_probes

    def backwards(pay):  # rewarded, and "holding" it would pay more than enough to warn about a pose
        return {"name": BACKWARDS_PROBE, "n": 100, "loss_p50": 0.05, "reward_mean": pay, "rewarded": 0.9}

    band, held_out_pay = RewardMapping(0.01, 0.1, 5.0, 1.0), 0.96
    for row in (backwards(0.95), dict(backwards(0.95), pose_episode_r_sim=950.0)):
        _print_probes([row], band, 1000, 3388.7, held_out_pay)
        (warning,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("warning:")]
        assert "pays the demonstrated motion run backwards 99% of what it pays held-out demonstration" in warning
        assert "R_sim does not tell the motion's direction" in warning and "holding it" not in warning
    _print_probes([backwards(0.9 * DIRECTION_BLIND_SHARE * held_out_pay)], band, 1000, 3388.7, held_out_pay)
    assert "warning:" not in capsys.readouterr().out  # below the share: a band that knows the direction


def test_a_stacked_band_that_pays_a_held_pose_is_told_to_try_a_longer_frame_offset(capsys):
    """HalfCheetah without velocities, stacked at k 1, paid a held pose 0.94 per state (k 2: 0.25): the warning about
    the held pose names the next offset when the band is stacked, and only then."""
    from rllib_moeguide.calibration import STILL_PROBE
    from rllib_moeguide.rewards import RewardMapping
    from rllib_moeguide.tools.calibrate import _print_probes

    held = {"name": STILL_PROBE, "n": 100, "loss_p50": 0.005, "reward_mean": 0.94, "rewarded": 0.99}
    held.update(pose_episode_r_sim=940.0, pose_episode_r_sim_novelty=94.0, pose_episode_r_sim_recent=188.0)
    band = RewardMapping(0.01, 0.1, 5.0, 1.0)
    _print_probes([held], band, 1000, 3388.7, 0.97, True, 2)
    (warning,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("warning:")]
    assert f"warning: {STILL_PROBE} is rewarded" in warning
    assert "try --frame-offset 3 (.moe_guide(frame_offset=3))" in warning
    _print_probes([held], band, 1000, 3388.7, 0.97)  # not stacked: a pose is a pose, no offset to change
    assert "--frame-offset" not in capsys.readouterr().out


def test_calibrate_rejects_bad_arguments(tmp_path):
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--episodes",
        "0",
        "--out",
        str(tmp_path),
        timeout=120,
    )
    assert proc.returncode == 2 and "--episodes must be >= 1" in proc.stderr


def test_calibrate_takes_sparse_env_ids_and_rejects_unknown_envs_before_fitting(tmp_path):
    # The rllib_moeguide/Sparse* ids are registered by the package, not by Gymnasium.
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Ant-v5",
        "--num-demos",
        "1",
        "--env",
        "rllib_moeguide/SparseAnt-v5",
        "--episodes",
        "1",
        "--epochs",
        "5",
        "--out",
        str(tmp_path),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "calibration.json").read_text())["num_other"] > 0
    proc = run_forked(
        "-m",
        "rllib_moeguide.calibrate",
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Nope-v9",
        "--out",
        str(tmp_path),
        timeout=120,
    )
    assert proc.returncode == 2 and "--env 'Nope-v9': not a registered Gymnasium env" in proc.stderr
    assert "fitting" not in proc.stdout


def test_inspect_writes_the_figure(tmp_path):
    model = tmp_path / "m.pt"
    run_forked(
        "-m",
        "rllib_moeguide.quickstart",
        "--epochs",
        "100",
        "--random-episodes",
        "1",
        "--save-model",
        str(model),
        check=True,
        timeout=300,
    )
    out = tmp_path / "inspect.png"
    proc = run_forked(
        "-m",
        "rllib_moeguide.inspect",
        "--model",
        str(model),
        "--demos",
        "shipped:Swimmer-v5",
        "--env",
        "Swimmer-v5",
        "--l-min",
        "0.01",
        "--l-max",
        "0.5",
        "--episodes",
        "1",
        "--out",
        str(out),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 20_000 and "rewarded" in proc.stdout
    bad = run_forked(
        "-m",
        "rllib_moeguide.inspect",
        "--model",
        str(model),
        "--demos",
        "shipped:Hopper-v5",
        "--env",
        "Hopper-v5",
        "--l-min",
        "0.01",
        "--l-max",
        "0.5",
        timeout=300,
    )
    assert bad.returncode == 2 and "--demos have 11 features, --model 8" in bad.stderr


def test_gridworld_gaps_writes_figure_and_table(tmp_path):
    proc = run_forked(
        "-m",
        "rllib_moeguide.gridworld",
        "gaps",
        "--out",
        str(tmp_path),
        "--seeds",
        "1",
        "--size",
        "12",
        "--steps",
        "100",
        "--gaps",
        "0",
        "4",
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "gaps.png").stat().st_size > 5_000
    table = (tmp_path / "gaps.md").read_text()
    assert "| G=0 |" in table and "| G=4 |" in table


def test_gridworld_landscape_writes_the_figure(tmp_path):
    proc = run_forked(
        "-m",
        "rllib_moeguide.gridworld",
        "landscape",
        "--out",
        str(tmp_path),
        "--size",
        "8",
        "--experts",
        "1",
        "2",
        "--epochs",
        "200",
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "landscape.png").stat().st_size > 10_000


def test_calibrate_and_inspect_score_frame_stacked_states(tmp_path):
    """--frame-stack with an 'auto' size: the stacked band tells the reversed gait from the demonstrations (no
    direction warning) where the posture-only band cannot; the landscape of the stacked model needs --frame-offset."""
    common = ["--demos", "shipped:Swimmer-v5", "--env", "Swimmer-v5", "--episodes", "2", "--epochs", "200"]
    hidden = ["--unobserved-features", "vx", "vy", "vangle", "vjoint1", "vjoint2"]
    proc = run_forked(
        "-m", "rllib_moeguide.calibrate", *common, *hidden, "--frame-stack", "--num-experts", "1",
        "--bottleneck", "auto", "--out", str(tmp_path / "stacked"), timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "model size auto -> 1 expert(s), bottleneck" in proc.stdout
    assert "the band pays the demonstrated motion run backwards" not in proc.stdout
    assert "observe the velocities" not in proc.stdout  # they are unobserved: what stacking is for
    result = json.loads((tmp_path / "stacked" / "calibration.json").read_text())
    assert result["frame_offset"] == 1 and result["model"]["obs_dim"] == 16
    assert any(d["name"].startswith("d(") for d in result["dominant_features"])  # the changes carry loss too
    observed = run_forked("-m", "rllib_moeguide.calibrate", *common, "--frame-stack", "--epochs", "20",
                          "--out", str(tmp_path / "observed"), timeout=600)  # fmt: skip
    assert observed.returncode == 0, observed.stderr
    assert "warning: --frame-stack on demonstrations that observe the velocities" in observed.stdout
    assert "5210 ± 502 plain" in observed.stdout
    bad = run_forked("-m", "rllib_moeguide.calibrate", *common, "--frame-stack", "--frame-offset", "0",
                     "--out", str(tmp_path / "bad"), timeout=300)  # fmt: skip
    assert bad.returncode == 2 and "frame_offset (0) must be an integer >= 1" in bad.stderr

    from rllib_moeguide.demos import load_demos
    from rllib_moeguide.demos.stacking import stack_demos
    from rllib_moeguide.similarity import Autoencoder

    stacked = load_demos(stack_demos(load_demos("shipped:Swimmer-v5"), 2), gap=5)
    model = Autoencoder(16, bottleneck=3).fit(stacked.states, epochs=50)
    model.save(tmp_path / "stacked.pt")
    inspect = ["-m", "rllib_moeguide.inspect", "--model", str(tmp_path / "stacked.pt"), "--demos",
               "shipped:Swimmer-v5", "--env", "Swimmer-v5", "--l-min", "0.01", "--l-max", "0.5", "--episodes", "1",
               "--out", str(tmp_path / "landscape.png")]  # fmt: skip
    missing = run_forked(*inspect, timeout=300)
    assert missing.returncode == 2 and "a model of frame-stacked states has 16: give --frame-offset" in missing.stderr
    drawn = run_forked(*inspect, "--frame-offset", "2", timeout=300)
    assert drawn.returncode == 0, drawn.stderr
    assert (tmp_path / "landscape.png").stat().st_size > 20_000
