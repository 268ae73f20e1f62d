"""A sweep on a disk too small for it, on a real filesystem of a few MB (a tmpfs mounted for the test).

Refused before Ray starts when the estimate does not fit; stopped at its last checkpoints with one line when the disk
fills during the run, then finished by ``--resume`` once space is freed, every record whole and none twice -- also
when Tune's state file was cut short (restored from its backup; without one, refused in one line, no traceback).
"""

import csv
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time

import pytest

from .forked import run_forked

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SWEEP = textwrap.dedent(
    """
    name: fill
    stop_env_steps: 1500
    seeds: [0]
    checkpoint_every: 2
    max_failures: 3
    max_concurrent: 2
    base:
      environment: {env: Swimmer-v5, env_config: {max_episode_steps: 100}}
      env_runners: {num_env_runners: 0}
      training:
        num_steps_sampled_before_learning_starts: 100
        train_batch_size_per_learner: 32
        replay_buffer_config: {type: PrioritizedEpisodeReplayBuffer, capacity: 2000}
      rl_module: {model_config: {fcnet_hiddens: [32, 32], fcnet_activation: relu, head_fcnet_hiddens: []}}
      reporting: {min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}  # 100 steps each, any box
      moe_guide: {demos: "shipped:Swimmer-v5", gap: 5, num_experts: 1, bottleneck: 3, similarity_epochs: 100,
                  l_min: 0.01, l_max: 0.1, steepness: 20, pretrain_steps: 0}
    variants:
      - label: ER-only
        moe_guide: {method: er}
      - label: MoE-GUIDE
        moe_guide: {method: moe_guide, decay: 0.999999}
    """
)


@pytest.fixture
def small_filesystem(tmp_path):
    """A tmpfs mounted at tmp_path/fs whose size the test sets (``resize(megabytes)``); skipped where mounting is not
    allowed (not root, no tmpfs)."""
    mount = tmp_path / "fs"
    mount.mkdir()

    def resize(megabytes: int, *, first: bool = False) -> None:
        options = f"size={megabytes}m" if first else f"remount,size={megabytes}m"
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mount)], capture_output=True)
        if done.returncode != 0:
            if first:
                pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip() or done.returncode})")
            raise RuntimeError(done.stderr.decode())

    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a small filesystem needs root and mount(8)")
    resize(64, first=True)
    try:
        yield mount, resize
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def _sweep_file(tmp_path):
    path = tmp_path / "disk.yaml"
    path.write_text(SWEEP)
    return str(path)


def _tune(*args, timeout=900):
    return subprocess.run(
        [sys.executable, "-m", "rllib_moeguide.tune", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def test_the_dry_run_says_what_the_sweep_writes(tmp_path):
    done = run_forked("-m", "rllib_moeguide.tune", "--config", _sweep_file(tmp_path), "--dry-run", cwd=ROOT)
    assert done.returncode == 0, done.stderr
    line = next(line for line in done.stdout.splitlines() if line.startswith("disk: "))
    assert "on disk at the peak (checkpoints" in line and "records" in line and "report" in line


def test_a_sweep_too_big_for_its_disk_is_refused_before_ray_starts(tmp_path, small_filesystem):
    mount, resize = small_filesystem
    resize(1)
    out = mount / "out"
    done = run_forked("-m", "rllib_moeguide.tune", "--config", _sweep_file(tmp_path), "--output", str(out), cwd=ROOT)
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(errors) == 1, done.stderr
    assert errors[0].startswith(f"error: {out}: ") and "free, the sweep needs ~" in errors[0]
    assert "not enough space" in errors[0] and "--ignore-disk-space" in errors[0]
    assert "started a local Ray" not in done.stdout and not (out / "fill").exists()  # nothing started or written


def _checkpoints(experiment):
    return sorted(experiment.glob("*/checkpoint_*"))


def _every_trial_checkpointed(experiment, trials: int) -> bool:
    """Both of the sweep's trials started and wrote a checkpoint (the first one's alone is a race: on an idle box the
    disk filled before the second had any, and there was nothing of it to check)."""
    started = [d for d in experiment.glob("*") if d.is_dir() and (d / "params.json").exists()]
    return len(started) == trials and all(any(d.glob("checkpoint_*")) for d in started)


def _rows(path):
    with open(path, newline="") as handle:
        text = handle.read()
    assert text.endswith("\n"), f"{path} ends in a partial row"
    return list(csv.DictReader(text.splitlines()))


def test_a_disk_that_fills_during_a_sweep_stops_it_and_resume_finishes_it(tmp_path, small_filesystem):
    mount, _ = small_filesystem
    config = _sweep_file(tmp_path)
    out = mount / "out"
    experiment = out / "fill"
    filler = mount / "filler.bin"
    with open(tmp_path / "run.log", "w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "rllib_moeguide.tune", "--config", config, "--output", str(out)],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.time() + 600
        while not _every_trial_checkpointed(experiment, 2) and proc.poll() is None and time.time() < deadline:
            time.sleep(0.2)
        assert proc.poll() is None, "the sweep ended before both trials had a checkpoint"
        # Another program fills the disk: 1 MB stays free, less than the trials' next checkpoints.
        free = shutil.disk_usage(mount).free
        with open(filler, "wb") as handle:
            handle.write(b"\0" * (free - 1_000_000))
        proc.wait(timeout=300)
    said = (tmp_path / "run.log").read_text()
    assert proc.returncode == 1, said[-3000:]
    stopped = [line for line in said.splitlines() if line.startswith("error: disk nearly full: ")]
    assert len(stopped) == 1, said[-3000:]
    assert "then rerun the same command with --resume" in stopped[0]
    assert "Traceback" not in said and "No space left on device" not in said  # stopped before any write failed
    for trial in [d for d in experiment.iterdir() if d.is_dir() and (d / "params.json").exists()]:
        newest = sorted(trial.glob("checkpoint_*"))[-1]
        assert (newest / "rllib_checkpoint.json").is_file()
        _rows(trial / "episodes.csv")  # whole rows only

    # Tune's state cut short as a full disk cut it before this guard existed; a copy without the backup is refused.
    state = sorted(experiment.glob("experiment_state-*.json"))[-1]
    assert (experiment / "experiment_state.backup.json").is_file()
    state.write_text(state.read_text()[: len(state.read_text()) // 2])
    bare = tmp_path / "bare"
    shutil.copytree(out, bare, ignore=shutil.ignore_patterns("filler.bin", "experiment_state.backup.json"))
    refused = run_forked("-m", "rllib_moeguide.tune", "--config", config, "--output", str(bare), "--resume", cwd=ROOT)
    assert refused.returncode == 2
    lines = [line for line in refused.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "is damaged" in lines[0] and "no readable backup" in lines[0], refused.stderr
    assert "Traceback" not in refused.stderr + refused.stdout

    filler.unlink()  # space freed
    resumed = _tune("--config", config, "--output", str(out), "--resume")
    assert resumed.returncode == 0, resumed.stdout[-3000:] + resumed.stderr[-3000:]
    assert "was damaged" in resumed.stderr and "replaced by its backup" in resumed.stderr
    assert (state.parent / (state.name + ".damaged")).is_file()  # kept, beside the restored one
    trials = [d for d in experiment.iterdir() if d.is_dir() and (d / "result.json").exists()]
    assert len(trials) == 2
    for trial in trials:
        last = json.loads((trial / "result.json").read_text().splitlines()[-1])
        steps = last["env_runners"]["num_env_steps_sampled_lifetime"]
        assert steps >= 1500
        if "MoE-GUIDE" in trial.name:
            assert last["moe_guide"]["num_r_sim_computed_lifetime"] == steps  # one R_sim per transition
    report = _rows(experiment / "report" / "episodes.csv")
    for name in {row["trial"] for row in report}:
        ends = [float(row["env_steps"]) for row in report if row["trial"] == name]
        assert ends == sorted(set(ends)) and ends[-1] >= 1500  # every episode once, in order, to the end


def test_a_report_that_does_not_fit_leaves_the_previous_one_and_says_so(tmp_path, small_filesystem):
    mount, resize = small_filesystem
    sweep = mount / "sweep"
    shutil.copytree(os.path.join(ROOT, "tests", "data", "recorded_sweep"), sweep)
    first = run_forked("-m", "rllib_moeguide.report", str(sweep), cwd=ROOT)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in (sweep / "report").iterdir()}
    filler = mount / "filler.bin"
    with open(filler, "wb") as handle:  # the disk fills: 20 KB stay free, less than the report's figure
        handle.write(b"\0" * (shutil.disk_usage(mount).free - 20_000))
    again = run_forked("-m", "rllib_moeguide.report", str(sweep), cwd=ROOT)
    assert again.returncode == 1
    lines = [line for line in again.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: the report could not be written: ") and "free" in lines[0]
    assert {p.name: p.read_bytes() for p in (sweep / "report").iterdir()} == before  # the old report, whole
    assert [p for p in (sweep / "report").iterdir() if p.name.startswith(".writing-")] == []  # no staging left


def test_a_full_disk_is_told_from_other_errors():
    import errno

    from rllib_moeguide.tune.guard import is_disk_full

    assert is_disk_full(OSError(errno.ENOSPC, "No space left on device"))
    assert is_disk_full(OSError(errno.EDQUOT, "Disk quota exceeded"))
    try:  # wrapped, as a checkpoint save's error reaches Tune
        try:
            raise OSError(errno.ENOSPC, "No space left on device")
        except OSError as err:
            raise RuntimeError("save failed") from err
    except RuntimeError as wrapped:
        assert is_disk_full(wrapped)
    assert is_disk_full("ray.exceptions.RayTaskError: OSError: [Errno 28] No space left on device: '/out/x'")
    assert not is_disk_full(OSError(errno.EACCES, "Permission denied"))
    assert not is_disk_full("ValueError: bad config") and not is_disk_full(None)
