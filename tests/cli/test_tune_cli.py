"""`python -m rllib_moeguide.tune` and `python -m rllib_moeguide.report` (the tune.report command by its short
name): schema errors, dry-run counts, real sweeps."""

import functools
import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from rllib_moeguide.tune.sweep import SweepError, load_sweep

from .forked import run_forked

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIGS = os.path.join(ROOT, "tune_configs")
RECORDED = os.path.join(ROOT, "tests", "data", "recorded_sweep")


def run(module, *args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


def cli(module, *args, timeout=600):
    """A command that starts no Ray cluster (a dry run, a report, a refusal), as ``run`` but forked from a process that
    imported the libraries once (tests/cli/forked.py): the same exit code and output, ~0.5 s instead of ~5 s."""
    return run_forked("-m", module, *args, cwd=ROOT, timeout=timeout)


def write(tmp_path, text):
    path = tmp_path / "sweep.yaml"
    path.write_text(textwrap.dedent(text))
    return str(path)


MINIMAL = """
name: t
stop_env_steps: 100
base:
  environment: {env: Pendulum-v1}
  moe_guide: {method: er}
"""


class TestSchema:
    @pytest.mark.parametrize(
        "text, message",
        [
            (MINIMAL + "colour: blue\n", r"unknown top-level key 'colour'; allowed"),
            (
                MINIMAL.replace("stop_env_steps: 100", "stop_env_steps: many"),
                r"stop_env_steps must be a int, got 'many'",
            ),
            (MINIMAL.replace("stop_env_steps: 100", "stop_env_steps: 0"), r"stop_env_steps must be >= 1, got 0"),
            (MINIMAL.replace("name: t\n", ""), r"missing required key 'name'"),
            (MINIMAL + "seeds: [1, two]\n", r"seeds must be a non-empty list of integers"),
            (
                MINIMAL.replace("  moe_guide: {method: er}", "  curiosity: {beta: 1}"),
                r"base: unknown section 'curiosity'; allowed",
            ),
            (
                MINIMAL.replace("{method: er}", "{method: er, num_expert: 3}"),
                r"base.moe_guide: unknown key 'num_expert'; allowed: \[.*'num_experts'",
            ),
            (
                MINIMAL.replace("{method: er}", "{method: {grid_search: []}}"),
                r"base.moe_guide.method: grid_search must be the only key and a non-empty list",
            ),
            (
                MINIMAL.replace("{method: er}", "{method: {grid_search: [er, best]}}"),
                r"trial 'best': MoEGuideConfig.moe_guide\(method='best'\): must be one of",
            ),
            (
                MINIMAL.replace("{method: er}", "{method: moe_guide, l_min: 0.5, l_max: 0.1, demos: x.npz}"),
                r"l_min \(0.5\) must be < l_max \(0.1\)",
            ),
            (MINIMAL + "variants: [{label: 3}]\n", r"variants\[0\].label must be a string"),
            (MINIMAL + "name: again\n", r"not valid YAML .*duplicate key 'name'"),
            (MINIMAL.replace("name: t", "name: '..'"), r"name must be one safe path component"),
            (MINIMAL.replace("name: t", "name: a/b"), r"name must be one safe path component"),
            (MINIMAL + "seeds: [0, 1, 0]\n", r"seeds lists \[0\] more than once"),
            (MINIMAL + "algorithm: td3\n", r"algorithm must be one of \['ppo', 'sac'\], got 'td3'"),
            (
                MINIMAL + "  fast_path: {replay_ratio: 2}\n" + "algorithm: ppo\n",
                r"base: section 'fast_path' does not apply to algorithm 'ppo' \(MoEGuidePPOConfig has no "
                r".fast_path\(\)\)",
            ),
            (
                MINIMAL.replace("{method: er}", "{method: er_rnd}") + "algorithm: ppo\n",
                r"MoEGuidePPOConfig.moe_guide\(method='er_rnd'\): PPO supports",
            ),
            (
                MINIMAL + "variants: [{label: A, moe_guide: {method: er}}, {label: A, moe_guide: {method: er_rnd}}]\n",
                r"two trials are both 'A' on env Pendulum-v1 with seed None \(variants 0 and 1\)",
            ),
            (
                MINIMAL + "variants: [{label: A, training: {replay_buffer_config: {capacity: {grid_search: []}}}}]\n",
                r"variants\[0\].training.replay_buffer_config.capacity: grid_search must be the only key and a "
                r"non-empty list",
            ),
            (
                MINIMAL + "variants: [{label: A, training: {gamma: 1.5}}]\n",
                r"trial 'A': MoEGuideConfig.training\(gamma=1.5\): must be a number in \(0, 1\]",
            ),
            (
                MINIMAL + "variants: [{label: A, training: {actor_lr: .nan}}]\n",
                r"training\(actor_lr=nan\): must be a finite number > 0",
            ),
            (
                MINIMAL + "variants: [{label: A, training: {train_batch_size_per_learner: 0}}]\n",
                r"training\(train_batch_size_per_learner=0\): must be an integer >= 1",
            ),
            (
                MINIMAL.replace("{env: Pendulum-v1}", "{env: rllib_moeguide/PointMaze_UMaze-v0}").replace(
                    "{method: er}",
                    "{method: er_pretrain, pretrain_steps: 100, demos: 'shipped:rllib_moeguide/PointMaze_UMaze-v0'}",
                ),
                r"trial 'er_pretrain': env 'rllib_moeguide/PointMaze_UMaze-v0': moe_guide pretrain_steps=100 "
                r"resets episodes to demonstration "
                r"states, which needs a Gymnasium MuJoCo env",
            ),
            (MINIMAL + "cpus_per_trial: 2\n", r"unknown top-level key 'cpus_per_trial'"),
            (MINIMAL + "final_episodes: 0\n", r"final_episodes must be >= 1, got 0"),
            (MINIMAL + "reading: [a, b]\n", r"reading must be a str, got \['a', 'b'\]"),
            (
                MINIMAL.replace(
                    "{env: Pendulum-v1}", "{env: rllib_moeguide/PointMaze_UMaze-v0, env_config: {action_repeat: 0}}"
                ),
                r"action_repeat must be an integer >= 1, got 0",
            ),
            (
                MINIMAL.replace("Pendulum-v1", "Swimer-v5"),
                r"trial 'er': env 'Swimer-v5' is not a registered Gymnasium env; did you mean \['Swimmer-v5'",
            ),
            (
                MINIMAL.replace("Pendulum-v1", "Swimmer-v5").replace(
                    "{method: er}", "{method: moe_guide, demos: 'shipped:Hopper-v5', l_min: 0.01, l_max: 0.1}"
                ),
                r"moe_guide\(demos='shipped:Hopper-v5'\): the demonstrations have 11 features but env "
                r"'Swimmer-v5' has 8 observation features",
            ),
            (
                MINIMAL.replace("Pendulum-v1", "Swimmer-v5").replace(
                    "{method: er}",
                    "{method: moe_guide, demos: 'shipped:Swimmer-v5', gap: 1000, l_min: 0.01, l_max: 0.1}",
                ),
                r"moe_guide gap=1000 leaves 1 state\(s\) of 'shipped:Swimmer-v5'; the similarity model needs "
                r"at least 2",
            ),
            (
                MINIMAL.replace("Pendulum-v1", "Swimmer-v5").replace(
                    "{method: er}",
                    "{method: moe_guide, demos: 'shipped:Swimmer-v5', num_demos: 3, l_min: 0.01, l_max: 0.1}",
                ),
                r"num_demos=3.*holds only 1 episode",
            ),
            (
                MINIMAL.replace("Pendulum-v1", "Swimmer-v5").replace(
                    "{method: er}",
                    "{method: moe_guide, demos: 'shipped:Swimmer-v5', drop_features: [9], l_min: 0.01, l_max: 0.1}",
                ),
                r"drop_features=\[9\]: drop_features: index 9 out of range for 8 features",
            ),
            (
                MINIMAL.replace(
                    "{method: er}", "{method: moe_guide, demos: 'shipped:Swimmer-v4', l_min: 0.01, l_max: 0.1}"
                ),
                r"shipped demonstrations are of the v5 envs, not 'Swimmer-v4'",
            ),
            ("just a string\n", r"the top level must be a mapping"),
            ("name: [unclosed\n", r"not valid YAML"),
        ],
    )
    def test_errors_name_the_key_and_what_is_allowed(self, tmp_path, text, message):
        with pytest.raises(SweepError, match=message):
            load_sweep(write(tmp_path, text))

    def test_missing_file(self):
        with pytest.raises(SweepError, match="does not exist"):
            load_sweep("nope.yaml")

    def test_grid_expansion_over_variants_and_seeds(self, tmp_path):
        path = write(
            tmp_path,
            MINIMAL
            + textwrap.dedent("""
            seeds: [0, 1, 2]
            variants:
              - label: A
                moe_guide: {method: er, decay: {grid_search: [0.9, 0.99]}}
              - label: B
                training: {tau: {grid_search: [0.005, 0.01]}}
                moe_guide: {method: er_rnd}
        """),
        )
        spec = load_sweep(path)
        assert len(spec.trials) == 2 * 2 * 3
        assert {t["label"] for t in spec.trials} == {"A", "B"}
        assert {t["sections"]["training"]["tau"] for t in spec.trials if t["label"] == "B"} == {0.005, 0.01}
        assert spec.scaled_stop(0.05) == 5

    def test_cli_rejects_bad_files_before_ray_starts(self, tmp_path):
        proc = cli("rllib_moeguide.tune", "--config", write(tmp_path, MINIMAL + "colour: blue\n"))
        assert proc.returncode == 2 and "unknown top-level key 'colour'" in proc.stderr
        assert "Started a local Ray instance" not in proc.stderr + proc.stdout
        proc = cli("rllib_moeguide.tune", "--config", write(tmp_path, MINIMAL), "--budget", "0")
        assert proc.returncode == 2 and "--budget must be in (0, 1000]" in proc.stderr


SHIPPED = {
    "smoke.yaml": 2,
    "quickstart.yaml": 6,
    "maze.yaml": 165,
    "perfect.yaml": 100,
    "imperfect.yaml": 60,
    "sparse.yaml": 90,
    "decay.yaml": 65,
    "lmin.yaml": 20,
    "gaps.yaml": 40,
    "experts.yaml": 20,
    "rnd_icm.yaml": 75,
    "repro_swimmer.yaml": 24,
    "repro_sparse.yaml": 9,
    "repro_maze.yaml": 20,
    "reduced.yaml": 39,
    "sparse_reduced.yaml": 27,
    "ppo.yaml": 12,
    "ablations.yaml": 54,
    "ablations_motion.yaml": 18,
    "ablations_motion_k2.yaml": 3,
}


@pytest.fixture(scope="module")
def shipped_dry_runs():
    """``--dry-run --budget 0.5`` of every shipped sweep file, in one subprocess (one import of Ray and RLlib, not 17):
    name -> (exit code, what it printed)."""
    code = textwrap.dedent("""
        import os, sys
        from rllib_moeguide.tune.cli import main
        for name in sys.argv[2:]:
            print("=== dry run of " + name, flush=True)
            rc = main(["--config", os.path.join(sys.argv[1], name), "--dry-run", "--budget", "0.5"])
            print("=== exit %d" % rc, flush=True)
    """)
    proc = subprocess.run(
        [sys.executable, "-c", code, CONFIGS, *sorted(SHIPPED)], capture_output=True, text=True, timeout=900, cwd=ROOT
    )
    runs = {}
    for chunk in proc.stdout.split("=== dry run of ")[1:]:
        name, _, rest = chunk.partition("\n")
        said, _, tail = rest.rpartition("=== exit ")
        runs[name] = (int(tail.split()[0]) if tail.strip() else None, said)
    return runs, proc.stderr


@pytest.mark.parametrize("name, trials", sorted(SHIPPED.items()))
def test_dry_run_counts_for_shipped_configs(shipped_dry_runs, name, trials):
    runs, stderr = shipped_dry_runs
    assert name in runs, f"the dry run of {name} printed nothing: {stderr[-3000:]}"
    returncode, stdout = runs[name]
    assert returncode == 0, stderr[-3000:]
    assert f": {trials} trial(s)," in stdout
    assert sum(line.strip().startswith("[") for line in stdout.splitlines()) == trials
    spec = load_sweep(os.path.join(CONFIGS, name))
    total = trials * spec.scaled_stop(0.5)
    rate = 310 if spec.algorithm == "ppo" else 45
    assert (
        f"cost: {trials} trial(s) x {spec.scaled_stop(0.5)} env steps = {total:,} env steps, about "
        f"{total / rate / 3600:,.1f} core-hours" in stdout
    )


def test_a_ppo_sweep_builds_ppo_configs_and_plans_say_so(tmp_path):
    from rllib_moeguide.rllib.ppo import MoEGuidePPOConfig
    from rllib_moeguide.rllib.sac import MoEGuideConfig
    from rllib_moeguide.tune.plan import sweep_plan
    from rllib_moeguide.tune.sweep import build_config
    from rllib_moeguide.tune.trial import MoEGuidePPOTrial, MoEGuideTrial, trainable_for

    spec = load_sweep(write(tmp_path, MINIMAL + "algorithm: ppo\n"))
    assert spec.algorithm == "ppo" and all(trial["algorithm"] == "ppo" for trial in spec.trials)
    config = build_config(spec.trials[0])
    assert type(config) is MoEGuidePPOConfig and not config.get("store_buffer_in_checkpoints")
    assert sweep_plan(spec, 100)["algorithm"] == "ppo" and trainable_for("ppo") is MoEGuidePPOTrial
    sac = load_sweep(write(tmp_path, MINIMAL))
    assert sac.algorithm == "sac" and type(build_config(sac.trials[0])) is MoEGuideConfig
    assert "algorithm" not in sweep_plan(sac, 100) and trainable_for("sac") is MoEGuideTrial  # SAC plans stay as before


def test_resume_refuses_another_algorithm(tmp_path):
    from rllib_moeguide.tune.plan import PLAN_FILE, plan_changes, sweep_plan

    sac = load_sweep(write(tmp_path, MINIMAL))
    (tmp_path / PLAN_FILE).write_text(json.dumps(sweep_plan(sac, 100)))
    ppo = load_sweep(write(tmp_path, MINIMAL + "algorithm: ppo\n"))
    assert plan_changes(str(tmp_path), sweep_plan(ppo, 100)) == ["algorithm sac -> ppo"]


def test_only_selects_variants_by_label():
    config = os.path.join(CONFIGS, "repro_sparse.yaml")
    proc = cli(
        "rllib_moeguide.tune", "--config", config, "--dry-run", "--only", "ER-only", "--only", "MoE-GUIDE (calibrated)"
    )
    assert proc.returncode == 0, proc.stderr
    listed = [line for line in proc.stdout.splitlines() if line.strip().startswith("[")]
    assert ": 6 trial(s)," in proc.stdout and len(listed) == 6
    assert (
        sum("ER-only" in line for line in listed) == 3 and sum("MoE-GUIDE (calibrated)" in line for line in listed) == 3
    )
    assert not any("paper settings" in line for line in listed)
    proc = cli("rllib_moeguide.tune", "--config", config, "--dry-run", "--only", "MoE-GUIDE")
    assert proc.returncode == 2 and "--only 'MoE-GUIDE': no variant has this label" in proc.stderr
    assert "'MoE-GUIDE (paper settings)'" in proc.stderr  # the allowed labels are listed


def test_env_selects_the_trials_of_one_env():
    config = os.path.join(CONFIGS, "reduced.yaml")
    proc = cli(
        "rllib_moeguide.tune",
        "--config",
        config,
        "--dry-run",
        "--env",
        "Ant-v5",
        "--env",
        "Swimmer-v5",
        "--only",
        "MoE-GUIDE",
    )
    assert proc.returncode == 0, proc.stderr
    listed = [line for line in proc.stdout.splitlines() if line.strip().startswith("[")]
    assert len(listed) == 6 and ": 6 trial(s)," in proc.stdout
    assert [line.split("env=")[1].split()[0] for line in listed] == ["Ant-v5"] * 3 + ["Swimmer-v5"] * 3
    assert all("  decay auto=0.99999  pretrain auto=10000" in line for line in listed)  # what the defaults resolve to
    assert "--env Ant-v5 --env Swimmer-v5: only the trials on these envs" in proc.stdout
    proc = cli("rllib_moeguide.tune", "--config", config, "--dry-run", "--env", "Hopper-v4")
    assert (
        proc.returncode == 2
        and "--env 'Hopper-v4': no trial runs on this env; the trials' envs: ['Hopper-v5'" in proc.stderr
    )


def test_seeds_replace_the_files_seeds():
    config = os.path.join(CONFIGS, "repro_swimmer.yaml")
    proc = cli("rllib_moeguide.tune", "--config", config, "--dry-run", "--seeds", "3", "4", "--only", "ER-only")
    assert proc.returncode == 0, proc.stderr
    listed = [line for line in proc.stdout.splitlines() if line.strip().startswith("[")]
    assert [line.split("seed=")[1].split()[0] for line in listed] == ["3", "4"]
    assert "--seeds 3 4: these seeds instead of the file's" in proc.stdout
    for bad in (["3", "3"], ["-1"]):
        proc = cli("rllib_moeguide.tune", "--config", config, "--dry-run", "--seeds", *bad)
        assert (
            proc.returncode == 2
            and f"error: --seeds must be distinct integers >= 0, got {' '.join(bad)}" in proc.stderr
        )
    assert load_sweep(config, seeds=[7]).trials[0]["sections"]["debugging"]["seed"] == 7


def test_every_shipped_config_is_listed_in_this_test():
    assert sorted(f for f in os.listdir(CONFIGS) if f.endswith(".yaml")) == sorted(SHIPPED)


def test_docs_sweep_table_matches_the_shipped_files():
    import importlib.util

    root = os.path.dirname(CONFIGS)
    spec = importlib.util.spec_from_file_location("sweep_table", os.path.join(root, "ci", "sweep_table.py"))
    table = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table)
    lines = table.table_lines()
    assert len(lines) == 2 + len(SHIPPED)
    assert "| `perfect.yaml` | 100 | 1,000,000 | 100,000,000 | 617.3 | 13 days | 19.3 h |" in lines
    written = table.written()
    assert written, "no page holds the sweep-table block"
    for page, page_lines in written.items():
        assert page_lines == lines, f"{page} is stale: run python ci/sweep_table.py --write"


def test_report_from_a_recorded_run(tmp_path):
    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    proc = cli("rllib_moeguide.report", str(experiment))
    assert proc.returncode == 0, proc.stderr
    report = experiment / "report"
    table = (report / "final_extrinsic.md").read_text()
    assert "| ER-only |" in table and "| MoE-GUIDE |" in table and "Swimmer-v5" in table
    assert (report / "learning_curves.png").stat().st_size > 5000
    import pandas as pd

    curves = pd.read_csv(report / "curves.csv")
    assert set(curves["method"]) == {"ER-only", "MoE-GUIDE"} and curves["env_steps"].max() == 400
    stats = pd.read_csv(report / "final_extrinsic.csv")
    assert len(stats) == 2 and (stats["count"] == 1).all()


def test_a_report_written_beside_its_trials_leaves_them_and_other_files_alone(tmp_path):
    """bench/ablations.py writes each env's report into the directory that holds its kept trials (``trials/``)."""
    from rllib_moeguide.tune.report import write_report

    shutil.copytree(RECORDED, tmp_path / "trials")
    (tmp_path / "notes.txt").write_text("mine")
    for _ in range(2):  # a second report replaces the first one's files, nothing else
        write_report(str(tmp_path / "trials"), out_dir=str(tmp_path))
    assert sorted(p.name for p in (tmp_path / "trials").iterdir()) == sorted(os.listdir(RECORDED))
    assert (tmp_path / "notes.txt").read_text() == "mine" and (tmp_path / "final_per_trial.csv").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".writing-")]


def test_report_keeps_the_resumed_run_of_repeated_iterations(tmp_path):
    # A resumed trial appends the iterations after its checkpoint again (and a kill may
    # leave a partial line): the curve holds each iteration once, the continuing run's.
    from rllib_moeguide.tune.report import collect_curves

    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    trial = next(p for p in experiment.iterdir() if "ER-only" in p.name)
    lines = (trial / "result.json").read_text().splitlines()
    resumed = [json.loads(line) for line in lines[1:]]
    for result in resumed:
        result["env_runners"]["episode_return_mean"] = 123.0
    (trial / "result.json").write_text("\n".join(lines + ['{"partial'] + [json.dumps(r) for r in resumed]) + "\n")
    curves = collect_curves(str(experiment))
    curve = curves[curves["method"] == "ER-only"]
    assert list(curve["iteration"]) == sorted({json.loads(line)["training_iteration"] for line in lines})
    assert (curve["extrinsic_return"].iloc[1:] == 123.0).all()


def test_report_states_episode_length_and_the_smoothing_window(tmp_path):
    # The recorded sweep (an old run: no episode records) logs no episode length and keeps RLlib's
    # window (100); a trial that logs episode_len_mean and smooths over 5 episodes must be reported
    # as such -- and as what RLlib's value is: the episodes that finished in the last iteration.
    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    proc = cli("rllib_moeguide.report", str(experiment))
    assert proc.returncode == 0, proc.stderr
    assert "finished in that iteration only (RLlib per-iteration window (at most 100))" in proc.stdout
    assert "last 100 episodes" not in proc.stdout and "episode length" not in proc.stdout
    for trial in experiment.iterdir():
        if not (trial / "params.json").is_file():
            continue
        params = json.loads((trial / "params.json").read_text())
        params["trial"]["sections"]["reporting"]["metrics_num_episodes_for_smoothing"] = 5
        (trial / "params.json").write_text(json.dumps(params))
        results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
        for i, result in enumerate(results):
            result["env_runners"]["episode_len_mean"] = 10.0 * (i + 1)
        (trial / "result.json").write_text("\n".join(json.dumps(r) for r in results) + "\n")
    proc = cli("rllib_moeguide.report", str(experiment))
    assert proc.returncode == 0, proc.stderr
    assert "(at most 5)" in proc.stdout and "at most 100" not in proc.stdout
    length = (experiment / "report" / "final_length.md").read_text()
    assert "Final mean episode length" in length and "| ER-only | 40.00 ± 0.00 (n=1) |" in length


def test_report_counts_checkpoint_episodes_over_the_whole_run(tmp_path):
    """final_per_trial's whole-run columns and checkpoints_reached.md, from episode records of a sparse env."""
    import pandas as pd

    from rllib_moeguide.tune.episodes import append_episodes

    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    record = lambda steps, cps: {
        "env_steps": steps,
        "return": float(cps),
        "length": 100,
        "intrinsic_return": None,
        "checkpoints": cps,
    }  # noqa: E731
    trials = {p.name: p for p in experiment.iterdir() if (p / "params.json").is_file()}
    er = next(p for n, p in trials.items() if "ER-only" in n)
    moe = next(p for n, p in trials.items() if "MoE-GUIDE" in n)
    append_episodes(str(er), 1, 1.0, [record(100, 0), record(200, 0), record(300, 0)])
    # reached in episodes 2 and 3 only: the final window of 1 episode (the last, 0) would hide it
    append_episodes(str(moe), 1, 1.0, [record(100, 0), record(200, 2), record(300, 1), record(400, 0)])
    proc = cli("rllib_moeguide.report", str(experiment), "--final-episodes", "1")
    assert proc.returncode == 0, proc.stderr
    per_trial = pd.read_csv(experiment / "report" / "final_per_trial.csv").set_index("row")
    assert per_trial.loc["MoE-GUIDE", "final_checkpoints"] == 0.0
    assert per_trial.loc[
        "MoE-GUIDE", ["recorded_episodes", "episodes_with_checkpoints", "first_checkpoint_env_steps"]
    ].tolist() == [4, 2, 200]
    assert per_trial.loc["ER-only", ["recorded_episodes", "episodes_with_checkpoints"]].tolist() == [3, 0]
    assert pd.isna(per_trial.loc["ER-only", "first_checkpoint_env_steps"])
    table = (experiment / "report" / "checkpoints_reached.md").read_text()
    assert "| ER-only | Swimmer-v5 | 0 of 1 | seed 0: 0 / 3 |" in table
    assert "| MoE-GUIDE | Swimmer-v5 | 1 of 1 | seed 0: 2 / 4, first at 200 |" in table
    assert "Checkpoints reached over the whole run" in proc.stdout
    # Not a sparse env (no checkpoints logged): counts of episodes only, no table.
    for trial in (er, moe):
        (trial / "episodes.csv").unlink()
        append_episodes(str(trial), 1, 1.0, [{**record(100, 0), "checkpoints": None}])
    proc = cli("rllib_moeguide.report", str(experiment))
    assert proc.returncode == 0, proc.stderr
    per_trial = pd.read_csv(experiment / "report" / "final_per_trial.csv")
    assert per_trial["recorded_episodes"].tolist() == [1, 1] and per_trial["episodes_with_checkpoints"].isna().all()
    assert not (experiment / "report" / "checkpoints_reached.md").exists() and "Checkpoints reached" not in proc.stdout


def test_report_counts_the_pretraining_episodes_that_reached_a_checkpoint(tmp_path):
    """Whether pretraining itself crosses a checkpoint (the sparse table's first diagnosis; the paper: never): the
    episodes that ended in an iteration at whose end the trial was still pretraining (result.json's
    moe_guide/pretraining), and how many of them reached one; no figure where the results do not log the phase."""
    import pandas as pd

    from rllib_moeguide.tune.episodes import append_episodes

    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    trials = {p.name: p for p in experiment.iterdir() if (p / "params.json").is_file()}
    er = next(p for n, p in trials.items() if "ER-only" in n)
    moe = next(p for n, p in trials.items() if "MoE-GUIDE" in n)
    results = [json.loads(line) for line in (moe / "result.json").read_text().splitlines()]
    assert [r["training_iteration"] for r in results] == [1, 2, 3, 4]
    for result, pretraining in zip(results, (1.0, 1.0, 0.0, 0.0)):  # pretraining until the end of iteration 2
        result["moe_guide"]["pretraining"] = pretraining
    (moe / "result.json").write_text("\n".join(json.dumps(r) for r in results) + "\n")
    record = lambda steps, cps: {
        "env_steps": steps,
        "return": float(cps),
        "length": 100,
        "intrinsic_return": 1.0,
        "checkpoints": cps,
    }  # noqa: E731
    for iteration, episodes in (
        (1, [record(100, 0), record(200, 1)]),
        (2, [record(300, 0)]),
        (3, [record(400, 2), record(500, 1)]),
    ):
        append_episodes(str(moe), iteration, float(iteration), episodes)
        append_episodes(str(er), iteration, float(iteration), [record(100 * iteration, 1)])
    proc = cli("rllib_moeguide.report", str(experiment))
    assert proc.returncode == 0, proc.stderr
    per_trial = pd.read_csv(experiment / "report" / "final_per_trial.csv").set_index("row")
    assert per_trial.loc[
        "MoE-GUIDE", ["pretraining_episodes", "pretraining_episodes_with_checkpoints", "episodes_with_checkpoints"]
    ].tolist() == [3, 1, 3]
    assert (
        per_trial.loc["ER-only", ["pretraining_episodes", "pretraining_episodes_with_checkpoints"]].isna().all()
    )  # not logged
    table = (experiment / "report" / "checkpoints_reached.md").read_text()
    assert "| MoE-GUIDE | Swimmer-v5 | 1 of 1 | seed 0: 3 / 5, first at 200; in pretraining 1 / 3 |" in table
    assert "| ER-only | Swimmer-v5 | 1 of 1 | seed 0: 3 / 3, first at 100 |" in table


def test_report_counts_falls_in_sparse_locomotion_envs(tmp_path):
    """An episode of a sparse locomotion env that ended before its time limit fell: counted over the whole run and as
    the share of the final window (the env_config's max_episode_steps is the limit when it sets one)."""
    import pandas as pd

    from rllib_moeguide.tune.episodes import append_episodes

    experiment = tmp_path / "smoke"
    shutil.copytree(RECORDED, experiment)
    trials = sorted(p for p in experiment.iterdir() if (p / "params.json").is_file())
    for trial in trials:  # the recorded Swimmer trials, relabelled as SparseAnt with 100-step episodes
        params = json.loads((trial / "params.json").read_text())
        params["trial"]["sections"]["environment"] = {
            "env": "rllib_moeguide/SparseAnt-v5",
            "env_config": {"max_episode_steps": 100},
        }
        (trial / "params.json").write_text(json.dumps(params))
    record = lambda steps, length, x=0.0: {
        "env_steps": steps,
        "return": 0.0,
        "length": length,
        "intrinsic_return": None,  # noqa: E731
        "checkpoints": 0,
        "x_progress": x,
    }
    append_episodes(
        str(trials[0]),
        1,
        1.0,
        [record(40, 40, 0.5), record(140, 100, 4.25), record(160, 20, -1.0), record(260, 100, 2.0)],
    )
    append_episodes(str(trials[1]), 1, 1.0, [record(100, 100), record(200, 100)])
    proc = cli("rllib_moeguide.report", str(experiment), "--final-episodes", "2")
    assert proc.returncode == 0, proc.stderr
    per_trial = pd.read_csv(experiment / "report" / "final_per_trial.csv").set_index("trial")
    assert per_trial.loc[trials[0].name, "falls"] == 2 and per_trial.loc[trials[0].name, "final_falls"] == 0.5
    assert per_trial.loc[trials[1].name, "falls"] == 0 and per_trial.loc[trials[1].name, "final_falls"] == 0.0
    assert "2 fell; furthest x 4.2" in (experiment / "report" / "checkpoints_reached.md").read_text()
    assert (experiment / "report" / "final_falls.md").is_file()
    # where the bodies ended up: the final window's mean and the run's furthest episode end
    assert (
        per_trial.loc[trials[0].name, "final_x_progress"] == 0.5
        and per_trial.loc[trials[0].name, "furthest_x_progress"] == 4.25
    )
    assert "Final mean x progress" in (experiment / "report" / "final_x_progress.md").read_text()
    # Without an env_config limit (as the sweep files run them) the wrapped dense env's 1000 steps is the limit: all
    # fell.
    for trial in trials:
        params = json.loads((trial / "params.json").read_text())
        params["trial"]["sections"]["environment"] = {"env": "rllib_moeguide/SparseAnt-v5"}
        (trial / "params.json").write_text(json.dumps(params))
    proc = cli("rllib_moeguide.report", str(experiment), "--final-episodes", "2")
    assert proc.returncode == 0, proc.stderr
    per_trial = pd.read_csv(experiment / "report" / "final_per_trial.csv").set_index("trial")
    assert per_trial.loc[trials[0].name, "falls"] == 4 and per_trial.loc[trials[1].name, "final_falls"] == 1.0


def test_report_refuses_bad_windows(tmp_path):
    shutil.copytree(RECORDED, tmp_path / "smoke")
    for flag in ("--final-episodes", "--curve-episodes"):
        proc = cli("rllib_moeguide.report", str(tmp_path / "smoke"), flag, "0")
        assert proc.returncode == 2 and f"error: {flag} must be >= 1, got 0" in proc.stderr


def test_report_on_a_missing_dir():
    proc = cli("rllib_moeguide.report", "/no/such/sweep")
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_quickstart_smoke_run_ends_with_a_summary_a_newcomer_can_read(tmp_path):
    """`make run`'s sweep at 15 % of its budget (900 env steps a trial, past the learning start) on two of its three
    seeds (both arms, a std over seeds in every row: what the summary needs), the summary."""
    proc = run(
        "rllib_moeguide.tune",
        "--config",
        os.path.join(CONFIGS, "quickstart.yaml"),
        "--output",
        str(tmp_path),
        "--budget",
        "0.15",
        "--seeds",
        "0",
        "1",
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    per_trial = (tmp_path / "quickstart" / "report" / "final_per_trial.csv").read_text().splitlines()
    assert len(per_trial) == 1 + 4 and all("rllib_moeguide/PointMaze_Medium-v0" in line for line in per_trial[1:])
    closing = proc.stdout[proc.stdout.index("== quickstart: ") :]
    lines = closing.splitlines()
    assert (
        lines[0].startswith("== quickstart: 4 trial(s) finished in ")
        and "2 method(s)/setting(s) x 2 seed(s), 900 env steps each" in lines[0]
    )
    assert lines[1] == (
        "rllib_moeguide/PointMaze_Medium-v0 -- final extrinsic return (each trial: mean of its last 10 episodes; "
        "mean ± std over seeds)"
    )
    assert (
        lines[2].lstrip().startswith("ER-only")
        and lines[3].lstrip().startswith("MoE-GUIDE")
        and "vs ER-only: " in lines[3]
    )
    assert "goal/checkpoints reached per episode" in lines[2]
    assert "What it means:" in closing and "Next: " in closing  # the sweep file's reading: text
    for name in ("final_extrinsic.md", "learning_curves.png", "trajectories.png"):
        assert (
            f"{tmp_path}/quickstart/report/{name}" in closing and (tmp_path / "quickstart" / "report" / name).is_file()
        )
    # The maze picture draws each trial's final policy: a whole episode from the maze's start cell.
    import pandas as pd

    from rllib_moeguide.envs.maze import MAZES
    from rllib_moeguide.tune.trajectories import final_paths, maze_cell_xy

    paths = final_paths(
        str(tmp_path / "quickstart"), pd.read_csv(tmp_path / "quickstart" / "report" / "final_per_trial.csv")
    )
    layout, start, _, _ = MAZES["medium"]
    assert len(paths) == 4 and all(len(p) == 121 for p in paths.values())  # 120 agent steps + the reset
    assert all(abs(p[0] - maze_cell_xy(layout, *start)).max() < 0.5 for p in paths.values())
    # bench/guidance.py scores a finished sweep's trials (their checkpoints) with the reward they trained with; the
    # demonstrations come from the trials' config (a spec string here, not given by value).
    scored = run_forked(
        os.path.join(ROOT, "bench", "guidance.py"),
        str(tmp_path / "quickstart"),
        "--no-write",
        "--episodes",
        "1",
        "--random-episodes",
        "1",
        cwd=ROOT,
        timeout=600,
    )
    assert scored.returncode == 0, scored.stdout[-2000:] + scored.stderr[-2000:]
    rows = [line for line in scored.stdout.splitlines() if line.startswith("| rllib_moeguide_PointMaze_Medium-v0_")]
    assert len(rows) == 4 and all("(checkpoint_" in row for row in rows), scored.stdout[-2000:]


def test_dry_run_is_quiet_unless_verbose():
    quiet = cli("rllib_moeguide.tune", "--config", os.path.join(CONFIGS, "smoke.yaml"), "--dry-run")
    assert quiet.returncode == 0 and "on the new API stack" not in quiet.stdout + quiet.stderr
    verbose = cli("rllib_moeguide.tune", "--config", os.path.join(CONFIGS, "smoke.yaml"), "--dry-run", "--verbose")
    assert verbose.returncode == 0 and "on the new API stack" in verbose.stderr


@pytest.mark.rllib
def _interrupted_sweep(tmp_path, text, name, ready):
    """Run a sweep file's text in a subprocess, SIGINT it once ``ready(out)`` holds (or it ends, or 600 s pass).

    Returns (return code, output directory, the run's log text).
    """
    import signal
    import time

    config = tmp_path / name
    config.write_text(text)
    out = tmp_path / "out"
    with open(tmp_path / "interrupted.log", "w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "rllib_moeguide.tune", "--config", str(config), "--output", str(out)],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.time() + 600
        while not ready(out) and time.time() < deadline and proc.poll() is None:
            time.sleep(1)
        proc.send_signal(signal.SIGINT)  # interrupt: Tune saves the experiment state
        proc.wait(timeout=300)
    return proc.returncode, out, (tmp_path / "interrupted.log").read_text()


def test_resume_continues_an_interrupted_sweep_without_losing_finished_trials(tmp_path):
    import json

    text = open(os.path.join(CONFIGS, "smoke.yaml")).read().replace("max_concurrent: 2", "max_concurrent: 1")
    # The second trial takes >= 40 s (4 iterations of >= 10 s), so the interrupt below lands inside it
    # even on an idle machine, where the tiny trials otherwise finish within a polling interval.
    slow = "    moe_guide: {method: moe_guide, decay: 0.999999}\n    reporting: {min_time_s_per_iteration: 10}"
    assert "    moe_guide: {method: moe_guide, decay: 0.999999}" in text
    text = text.replace("    moe_guide: {method: moe_guide, decay: 0.999999}", slow)

    def finished_trials(out):
        experiment = out / "smoke"
        if not experiment.is_dir():
            return []
        done = []
        for d in experiment.iterdir():
            lines = (d / "result.json").read_text().splitlines() if (d / "result.json").is_file() else []
            # Finished = its last result reached the sweep's stop (400 env steps in smoke.yaml).
            if lines and json.loads(lines[-1])["env_runners"]["num_env_steps_sampled_lifetime"] >= 400:
                done.append(d)
        return done

    returncode, out, said = _interrupted_sweep(tmp_path, text, "sequential.yaml", finished_trials)
    done = finished_trials(out)
    assert len(done) == 1, "the sweep was expected to be interrupted after its first trial"
    # The interrupted run says it is partial, in its last lines and in the report, and does not exit 0.
    assert returncode == 1, said[-3000:]
    assert (
        said.strip().splitlines()[-1]
        == "partial: 1 of 2 trials finished (400 env steps each); continue with `--resume`"
    )
    assert "**partial: 1 of 2 trials finished" in (out / "smoke" / "report" / "final_extrinsic.md").read_text()
    first_lines = (done[0] / "result.json").read_text()

    resumed = run(
        "rllib_moeguide.tune",
        "--config",
        str(tmp_path / "sequential.yaml"),
        "--output",
        str(out),
        "--resume",
        timeout=900,
    )
    assert resumed.returncode == 0, resumed.stdout[-3000:] + resumed.stderr[-3000:]
    assert len(finished_trials(out)) == 2
    assert (done[0] / "result.json").read_text() == first_lines  # the finished trial was not rerun
    assert "| ER-only |" in (out / "smoke" / "report" / "final_extrinsic.md").read_text()


def _checkpoint_state(checkpoint):
    import pickle

    with open(checkpoint / "algorithm_state.pkl", "rb") as handle:
        return pickle.load(handle)["moe_guide"]


def test_a_resumed_trial_keeps_its_replay_buffer(tmp_path):
    """Interrupted after a checkpoint and resumed with --resume, a sweep's trial learns on from the buffer it had:
    the transitions of the checkpoint stay in place (not refilled from scratch), R_sim is not computed again for
    them, and beta continues from the checkpoint's env step (sweeps keep buffers in checkpoints by default)."""
    text = open(os.path.join(CONFIGS, "smoke.yaml")).read()
    # 20 iterations of 100 env steps, a checkpoint after each: the interrupt (after the second) lands mid-run on a fast
    # box too (a minimum time per iteration would not do: the fast path fills it with more steps, and the trial ends in
    # two iterations).
    text = text.replace("stop_env_steps: 400", "stop_env_steps: 2000").replace(
        "checkpoint_every: 2", "checkpoint_every: 1"
    )
    text = text.replace("  - label: ER-only\n    moe_guide: {method: er}\n", "")
    text = text.replace("{method: moe_guide, decay: 0.999999}", "{method: moe_guide, decay: 0.999, novelty: recent}")
    assert "stop_env_steps: 2000" in text and "label: ER-only" not in text and "novelty: recent" in text

    def checkpoints(out):
        return sorted((out / "smoke").glob("*/checkpoint_*"))

    # Interrupted once the trial has checkpointed twice.
    returncode, out, said = _interrupted_sweep(tmp_path, text, "one.yaml", lambda out: len(checkpoints(out)) >= 2)
    assert returncode == 1, said[-3000:]
    # Tune restores the last checkpoint it registered: on a fast box that may be the one before the last on disk.
    saved = [_checkpoint_state(c) for c in checkpoints(out)]
    for state in saved:
        size = state["replay_buffer"]["size"]
        assert 0 < size < 2000 and size == state["guidance"]["env_steps"] == state["guidance"]["num_r_sim_computed"]

    resumed = run(
        "rllib_moeguide.tune", "--config", str(tmp_path / "one.yaml"), "--output", str(out), "--resume", timeout=900
    )
    assert resumed.returncode == 0, resumed.stdout[-3000:] + resumed.stderr[-3000:]
    trial = checkpoints(out)[-1].parent
    after = _checkpoint_state(checkpoints(out)[-1])
    buffer = after["replay_buffer"]
    # Every env step of the whole run is in the buffer, the checkpoint's first and unchanged.
    assert buffer["size"] == buffer["num_added"] == after["guidance"]["env_steps"] >= 2000

    # The buffer the trial was restored with is one of the saved ones, unchanged at the front of the final buffer.
    def kept_in_place(state):
        kept = state["replay_buffer"]
        return all(np.array_equal(buffer["data"][key][: kept["size"]], value) for key, value in kept["data"].items())

    matching = [state["replay_buffer"] for state in saved if kept_in_place(state)]
    assert matching, "the final buffer does not start with any checkpointed buffer: it was refilled after the restore"
    kept = max(matching, key=lambda b: b["size"])
    # R_sim once per transition over the whole run: the restored ones were not scored again.
    assert after["guidance"]["num_r_sim_computed"] == buffer["num_added"]
    # beta continued: the first result after the restore is beta0 * decay**(env steps of the whole run).
    rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    restored = next(
        r for r in rows if r.get("iterations_since_restore") == 1 and r["moe_guide"]["env_steps"] > kept["size"]
    )
    assert restored["moe_guide"]["beta"] == pytest.approx(0.999 ** restored["moe_guide"]["env_steps"], rel=1e-9)
    # The episode records span the whole run, the episodes before the checkpoint included (a resumed sweep once
    # replaced the output's episodes.csv with a file begun at the restored iteration): 100-step episodes end every
    # 100 env steps, from the first to the last.
    from rllib_moeguide.tune.episodes import read_episodes

    episodes = read_episodes(str(trial))
    ends = [int(r["env_steps"]) for r in episodes]
    assert ends == list(range(100, 100 * len(ends) + 1, 100)) and ends[-1] >= 2000, ends
    assert min(r["training_iteration"] for r in episodes) == 1


def test_an_interrupt_before_later_trials_exist_still_counts_them(tmp_path):
    """With max_concurrent 1 Tune creates the second trial only when the first ends: interrupted during the first,
    the run is partial with 0 of 2 trials finished (it once counted only the trials Tune had created: "0 of 1",
    and "1 of 1" -- exit 0 -- when the interrupt fell between the two)."""
    text = open(os.path.join(CONFIGS, "smoke.yaml")).read().replace("max_concurrent: 2", "max_concurrent: 1")
    # 30 iterations of 100 env steps: the interrupt lands inside the first trial on a fast or a loaded box (a
    # minimum time per iteration would not do: the fast path fills it with more steps, and a loaded driver may
    # handle the interrupt after the trial has already reached its stop -- "1 of 2").
    text = text.replace("stop_env_steps: 400", "stop_env_steps: 3000")
    assert "stop_env_steps: 3000" in text
    # Interrupted during the first trial, after its first result: the second does not exist yet.
    returncode, _, said = _interrupted_sweep(
        tmp_path, text, "slow.yaml", lambda out: bool(list((out / "smoke").glob("*/result.json")))
    )
    assert returncode == 1, said[-3000:]
    assert (
        said.strip().splitlines()[-1]
        == "partial: 0 of 2 trials finished (3000 env steps each); continue with `--resume`"
    )


def test_resume_without_a_previous_sweep(tmp_path):
    proc = cli(
        "rllib_moeguide.tune", "--config", os.path.join(CONFIGS, "smoke.yaml"), "--output", str(tmp_path), "--resume"
    )
    assert proc.returncode == 2 and "no restorable sweep" in proc.stderr


def _free_port():
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@functools.cache
def _can_hide_files():
    """What tests/cli/test_cluster.py needs (a private mount namespace): where it runs, it covers --address."""
    return (
        shutil.which("unshare") is not None
        and subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0
    )


@pytest.mark.rllib
@pytest.mark.skipif(
    _can_hide_files(), reason="tests/cli/test_cluster.py runs a sweep with --address on a two-node cluster here"
)
def test_address_joins_a_running_ray_cluster(tmp_path):
    """A real single-node cluster started with `ray start --head`; the sweep runs its trials there (where the two-node
    test of tests/cli/test_cluster.py cannot run: it is the only test of --address then)."""
    import tempfile
    import time

    ray_cli = os.path.join(os.path.dirname(sys.executable), "ray")
    port = _free_port()
    ray_tmp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's Unix sockets live under it (107-char limit)
    head = subprocess.Popen(
        [
            ray_cli,
            "start",
            "--head",
            "--block",
            f"--port={port}",
            "--node-ip-address=127.0.0.1",
            "--num-cpus=2",
            "--include-dashboard=false",
            f"--temp-dir={ray_tmp}",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        address = f"127.0.0.1:{port}"
        deadline = time.time() + 120
        while time.time() < deadline:
            probe = subprocess.run([ray_cli, "status", f"--address={address}"], capture_output=True, text=True)
            if probe.returncode == 0 and "CPU" in probe.stdout:
                break
            time.sleep(2)
        else:
            pytest.fail("the Ray head node did not come up")
        proc = run(
            "rllib_moeguide.tune",
            "--config",
            os.path.join(CONFIGS, "smoke.yaml"),
            "--output",
            str(tmp_path / "out"),
            "--address",
            address,
            timeout=900,
        )
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        assert "started a local Ray instance" not in proc.stdout
        assert f"joined the Ray cluster at {address}: 1 node(s), 2 CPUs" in proc.stdout
        assert (tmp_path / "out" / "smoke" / "report" / "final_extrinsic.md").is_file()
    finally:
        head.terminate()
        head.wait(timeout=60)
        # `ray stop` would also stop other Ray instances on this machine: end only this cluster's processes.
        subprocess.run(["pkill", "-f", ray_tmp], check=False)
        shutil.rmtree(ray_tmp, ignore_errors=True)


@pytest.mark.parametrize(
    "resources, threads",
    [
        ({"resources": {"num_cpus_for_main_process": 0.2}, "learners": {"num_cpus_per_learner": 0.2}}, 1),
        ({}, 1),  # RLlib's default request: one CPU
        ({"resources": {"num_cpus_for_main_process": 2}}, 2),
    ],
)
def test_trials_use_as_many_torch_threads_as_they_have_cpus(tmp_path, resources, threads):
    import torch

    from rllib_moeguide.tune.sweep import build_config
    from rllib_moeguide.tune.trial import _limit_torch_threads

    text = MINIMAL + "".join(f"  {section}: {values}\n" for section, values in resources.items())
    trial = load_sweep(write(tmp_path, text)).trials[0]
    before = torch.get_num_threads()
    try:
        _limit_torch_threads(build_config(trial))
        assert torch.get_num_threads() == threads
    finally:
        torch.set_num_threads(before)


def test_cpus_per_trial_sets_the_trials_request_and_its_torch_threads(tmp_path):
    """--cpus-per-trial N: Tune is asked N CPUs per trial (RLlib counts the larger of the main process's and the local
    Learner's request, so both are set) and torch runs floor(N) threads in it; the file's small request gives one."""
    import torch

    from rllib_moeguide.tune.sweep import set_cpus_per_trial, validated_config
    from rllib_moeguide.tune.trial import MoEGuideTrial, _limit_torch_threads

    text = MINIMAL + "  resources: {num_cpus_for_main_process: 0.2}\n  learners: {num_cpus_per_learner: 0.5}\n"
    spec = load_sweep(write(tmp_path, text))
    assert set_cpus_per_trial(spec, 2) == [0.5]  # the bundle before: the larger of the two requests
    trial = spec.trials[0]
    tune_config = {"trial": trial, "model_cache": str(tmp_path)}
    assert MoEGuideTrial.default_resource_request(tune_config).bundles[0]["CPU"] == 2
    before = torch.get_num_threads()
    try:
        _limit_torch_threads(validated_config(trial))
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    smaller = load_sweep(write(tmp_path, text))
    set_cpus_per_trial(smaller, 0.3)  # less than the Learner's 0.5: that request is lowered too
    config = validated_config(smaller.trials[0])
    assert config.algo_class.default_resource_request(config).bundles[0]["CPU"] == 0.3
    proc = cli("rllib_moeguide.tune", "--config", write(tmp_path, text), "--dry-run", "--cpus-per-trial", "2")
    assert proc.returncode == 0, proc.stderr
    assert "--cpus-per-trial 2: each trial asks 2 CPUs (the file: 0.5) and runs torch with 2 thread(s)" in proc.stdout
    proc = cli("rllib_moeguide.tune", "--config", write(tmp_path, text), "--dry-run", "--cpus-per-trial", "-1")
    assert proc.returncode == 2 and "error: --cpus-per-trial must be > 0, got -1" in proc.stderr


@pytest.mark.rllib
def test_a_sweep_of_the_first_layout_resumes_with_todays_code(tmp_path):
    """tests/data/legacy/sweep: a Tune experiment of the old layout (trainable rllib_moeguide.tune_trial.MoEGuideTrial,
    checkpoints naming rllib_moeguide.algorithm.MoEGuide), interrupted after its trial's second checkpoint."""
    legacy = os.path.join(ROOT, "tests", "data", "legacy")
    out = tmp_path / "out"
    shutil.copytree(os.path.join(legacy, "sweep"), out / "legacy")
    shutil.copy(os.path.join(legacy, "sweep.yaml"), tmp_path / "sweep.yaml")
    (trial_dir,) = [d for d in (out / "legacy").iterdir() if d.is_dir()]
    before = (trial_dir / "result.json").read_text().splitlines()
    proc = run(
        "rllib_moeguide.tune", "--config", str(tmp_path / "sweep.yaml"), "--output", str(out), "--resume", timeout=900
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    after = (trial_dir / "result.json").read_text().splitlines()
    assert after[: len(before)] == before and len(after) > len(before)  # continued, not restarted
    first_new = json.loads(after[len(before)])
    assert first_new["training_iteration"] == json.loads(before[-1])["training_iteration"] + 1
    assert json.loads(after[-1])["env_runners"]["num_env_steps_sampled_lifetime"] >= 3000  # the file's stop
    assert (out / "legacy" / "report" / "final_extrinsic.md").is_file()


EPISODES_SWEEP = """
name: episodes
stop_env_steps: 1200
seeds: [0]
final_episodes: 4
max_failures: 0
base:
  environment: {env: Pendulum-v1}
  env_runners: {num_env_runners: 0}
  training: {num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 16}
  rl_module: {model_config: {fcnet_hiddens: [16, 16], fcnet_activation: relu, head_fcnet_hiddens: []}}
  reporting: {min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}
  moe_guide: {method: er}
"""


@pytest.mark.rllib
def test_final_figures_are_the_mean_of_the_last_recorded_episodes(tmp_path):
    """12 iterations of 100 env steps, 6 Pendulum episodes of 200 steps; final_episodes: 4."""
    import pandas as pd

    out = tmp_path / "out"
    proc = run("rllib_moeguide.tune", "--config", write(tmp_path, EPISODES_SWEEP), "--output", str(out), timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (trial_dir,) = [d for d in (out / "episodes").iterdir() if (d / "params.json").is_file()]
    episodes = pd.read_csv(trial_dir / "episodes.csv")
    assert list(episodes["length"]) == [200] * 6 and list(episodes["env_steps"]) == [200, 400, 600, 800, 1000, 1200]
    assert (
        episodes["intrinsic_return"].isna().all() and episodes["checkpoints"].isna().all()
    )  # er without a model; not a sparse env
    # The recorded returns are the env's own episode sums: where exactly one episode ended in an
    # iteration, RLlib's episode_return_mean of that iteration is that episode's return.
    results = [json.loads(line) for line in (trial_dir / "result.json").read_text().splitlines()]
    single = {
        r["training_iteration"]: r["env_runners"]["episode_return_mean"]
        for r in results
        if r["env_runners"].get("num_episodes") == 1
    }
    assert len(single) == 6
    for _, episode in episodes.iterrows():
        assert episode["return"] == pytest.approx(single[episode["training_iteration"]], rel=1e-9)
    assert (
        "episodes" not in results[-1]["moe_guide"]
    )  # taken out of the result by the recorder (progress.csv stays flat)
    per_trial = pd.read_csv(out / "episodes" / "report" / "final_per_trial.csv")
    assert per_trial.loc[0, "final_extrinsic"] == pytest.approx(episodes["return"].iloc[-4:].mean())
    assert per_trial.loc[0, "episodes"] == 4 and per_trial.loc[0, "final_length"] == 200
    table = (out / "episodes" / "report" / "final_extrinsic.md").read_text()
    assert "the mean over its last 4 episodes" in table and f"{episodes['return'].iloc[-4:].mean():.2f}" in table
    # The report CLI can take another window.
    again = cli("rllib_moeguide.report", str(out / "episodes"), "--final-episodes", "2")
    assert again.returncode == 0 and "last 2 episodes" in again.stdout
    assert pd.read_csv(out / "episodes" / "report" / "final_per_trial.csv").loc[0, "final_extrinsic"] == pytest.approx(
        episodes["return"].iloc[-2:].mean()
    )


def test_episode_records_of_a_resumed_trial_keep_the_continuing_run(tmp_path):
    from rllib_moeguide.tune.episodes import append_episodes, read_episodes

    record = lambda steps, ret: {
        "env_steps": steps,
        "return": ret,
        "length": 100,
        "intrinsic_return": None,
        "checkpoints": None,
    }  # noqa: E731
    append_episodes(str(tmp_path), 1, 1.0, [record(100, 1.0)])
    append_episodes(str(tmp_path), 2, 2.0, [record(200, 2.0), record(250, 2.5)])
    append_episodes(str(tmp_path), 3, 3.0, [record(300, 3.0)])
    # Restored from the checkpoint of iteration 1: iterations 2 and 3 run again (other times).
    append_episodes(str(tmp_path), 2, 2.2, [record(200, 20.0)])
    append_episodes(str(tmp_path), 2, 2.2, [])  # a result without episodes writes no row
    with open(tmp_path / "episodes.csv", "a") as handle:
        handle.write("3,3.1,30")  # a line cut by a crash
    append_episodes(str(tmp_path), 3, 3.3, [record(300, 30.0)])
    rows = read_episodes(str(tmp_path))
    assert [(r["training_iteration"], r["return"]) for r in rows] == [(1, 1.0), (2, 20.0), (3, 30.0)]
    assert rows[0]["intrinsic_return"] is None and read_episodes(str(tmp_path / "nowhere")) is None


def test_a_file_begun_before_a_new_column_grows_on_in_its_own_columns(tmp_path):
    """A trial resumed with a newer version appends rows that its file's header can read (none dropped as ragged)."""
    from rllib_moeguide.tune.episodes import COLUMNS, append_episodes, read_episodes

    old = [c for c in COLUMNS if c != "x_progress"]
    (tmp_path / "episodes.csv").write_text(",".join(old) + "\n" + "1,1.0,100,5.0,100,,\n")
    append_episodes(
        str(tmp_path),
        2,
        2.0,
        [
            {
                "env_steps": 200,
                "return": 6.0,
                "length": 100,
                "intrinsic_return": None,
                "checkpoints": 1,
                "x_progress": 3.5,
            }
        ],
    )
    assert (tmp_path / "episodes.csv").read_text().splitlines()[0] == ",".join(old)
    rows = read_episodes(str(tmp_path))
    assert [(r["env_steps"], r["return"], r["checkpoints"]) for r in rows] == [(100, 5.0, None), (200, 6.0, 1)]
    assert "x_progress" not in rows[1]
    # a new file has every column; numpy numbers (what MuJoCo's infos hold) are written as plain numbers and read back
    append_episodes(
        str(tmp_path / "new"),
        1,
        1.0,
        [
            {
                "env_steps": np.int64(100),
                "return": np.float32(1.5),
                "length": 100,
                "checkpoints": np.int64(2),
                "x_progress": np.float64(2.25),
            }
        ],
    )
    assert "np." not in (tmp_path / "new" / "episodes.csv").read_text()
    # such a row written by an older version is not lost silently
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "episodes.csv").write_text(
        ",".join(COLUMNS) + "\n1,1.0,100,5.0,100,,0,np.float64(1.5)\n2,2.0,200,6.0,100,,0,0.5\n"
    )
    with pytest.warns(
        UserWarning, match=r"episodes.csv: skipped 1 row\(s\) with values that are not numbers \(first, line 2"
    ):
        assert [r["env_steps"] for r in read_episodes(str(bad))] == [200]
    row = read_episodes(str(tmp_path / "new"))[0]
    assert (row["env_steps"], row["return"], row["checkpoints"], row["x_progress"]) == (100, 1.5, 2, 2.25)


def test_budget_rescales_the_schedules_unless_asked_not_to(tmp_path):
    text = MINIMAL.replace(
        "{method: er}", "{method: er, decay: 0.99, pretrain_steps: 1000, demos: x.npz}"
    ) + textwrap.dedent("""
        variants:
          - label: A
            moe_guide: {method: er}
          - label: B
            moe_guide: {method: er, pretrain_steps: 0}
    """)
    path = write(
        tmp_path, text.replace("demos: x.npz", "demos: 'shipped:Swimmer-v5'").replace("Pendulum-v1", "Swimmer-v5")
    )
    from rllib_moeguide.tune.sweep import rescale_schedules

    spec = load_sweep(path)
    changes = rescale_schedules(spec, 0.1)
    a, b = (trial["sections"]["moe_guide"] for trial in spec.trials)
    assert (
        a["decay"] == pytest.approx(0.99**10)
        and a["pretrain_steps"] == 100
        and changes[0]["pretrain_steps"] == (1000, 100)
    )
    assert b["pretrain_steps"] == 0 and "pretrain_steps" not in changes[1]  # off stays off
    # beta at the reduced run's last step equals the full run's: 0.99**100 == (0.99**10)**10
    assert a["decay"] ** spec.scaled_stop(0.1) == pytest.approx(0.99**spec.stop_env_steps)
    proc = cli("rllib_moeguide.tune", "--config", path, "--budget", "0.1", "--dry-run")
    assert proc.returncode == 0, proc.stderr
    assert "decay 0.99->0.904382075" in proc.stdout and "pretrain_steps 1000->100" in proc.stdout
    kept = cli("rllib_moeguide.tune", "--config", path, "--budget", "0.1", "--budget-steps-only", "--dry-run")
    assert kept.returncode == 0 and "decay 0.99->" not in kept.stdout and "--budget-steps-only" in kept.stdout
    assert ": 2 trial(s), 10 env steps each" in kept.stdout
    full = cli("rllib_moeguide.tune", "--config", path, "--dry-run")
    assert "decay" not in full.stdout  # --budget 1: nothing to rescale
    spec_default = load_sweep(write(tmp_path, MINIMAL))
    (changed,) = rescale_schedules(spec_default, 0.5)
    # The default decay ('auto') follows the plan, which is rescaled: beta at the reduced run's end is the full run's.
    assert changed == {"planned_env_steps": (100, 50)}
    from rllib_moeguide.tune.sweep import validated_config

    config = validated_config(spec_default.trials[0])
    assert config.decay == "auto" and config.resolved_decay() ** 50 == pytest.approx(0.999999**1_000_000)


def test_output_that_is_a_file_is_a_one_line_error(tmp_path):
    target = tmp_path / "taken"
    target.write_text("not a directory")
    proc = cli("rllib_moeguide.tune", "--config", write(tmp_path, MINIMAL), "--output", str(target))
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        f"error: --output {str(target)!r} is a file; give a directory (created if missing)"
    ]


def test_a_second_run_into_the_same_output_is_refused(tmp_path):
    legacy = os.path.join(ROOT, "tests", "data", "legacy")
    shutil.copytree(os.path.join(legacy, "sweep"), tmp_path / "out" / "legacy")
    before = sorted(os.listdir(tmp_path / "out" / "legacy"))
    proc = cli("rllib_moeguide.tune", "--config", os.path.join(legacy, "sweep.yaml"), "--output", str(tmp_path / "out"))
    assert proc.returncode == 2 and "holds a sweep already: continue it with --resume" in proc.stderr
    assert sorted(os.listdir(tmp_path / "out" / "legacy")) == before  # nothing added to the old run


def test_resume_after_the_sweep_file_changed_is_refused(tmp_path):
    from rllib_moeguide.tune.plan import PLAN_FILE, sweep_plan

    legacy = os.path.join(ROOT, "tests", "data", "legacy")
    experiment = tmp_path / "out" / "legacy"
    shutil.copytree(os.path.join(legacy, "sweep"), experiment)
    (experiment / PLAN_FILE).write_text(json.dumps(sweep_plan(load_sweep(os.path.join(legacy, "sweep.yaml")), 3000)))
    text = open(os.path.join(legacy, "sweep.yaml")).read()
    edited = tmp_path / "sweep.yaml"
    edited.write_text(text.replace("stop_env_steps: 3000", "stop_env_steps: 6000").replace("gap: 5,", "gap: 4,"))
    proc = cli("rllib_moeguide.tune", "--config", str(edited), "--output", str(tmp_path / "out"), "--resume")
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "was started with another plan: stop_env_steps 3000 -> 6000" in proc.stderr
    assert "changed: ['moe_guide | env=Swimmer-v5 | seed=0']" in proc.stderr


def test_a_plan_stored_before_planned_env_steps_existed_is_not_a_change(tmp_path):
    """Sweeps started by an earlier version stored trial sections without the planned_env_steps the CLI now adds from
    stop_env_steps: resuming them is not refused for it; any other edit still is."""
    from rllib_moeguide.tune.plan import PLAN_FILE, plan_changes, sweep_plan

    spec = load_sweep(os.path.join(CONFIGS, "smoke.yaml"))
    plan = sweep_plan(spec, 400)
    old = json.loads(json.dumps(plan, default=repr))
    for sections in old["trials"].values():
        del sections["moe_guide"]["planned_env_steps"]
    (tmp_path / PLAN_FILE).write_text(json.dumps(old))
    assert plan_changes(str(tmp_path), plan) == []
    edited = json.loads(json.dumps(old))
    next(iter(edited["trials"].values()))["moe_guide"]["gap"] = 4
    (tmp_path / PLAN_FILE).write_text(json.dumps(edited))
    assert plan_changes(str(tmp_path), plan)[0].startswith("changed: ")


@pytest.mark.rllib
def test_smoke_sweep_end_to_end_into_a_filesystem_uri(tmp_path):
    """The CI smoke sweep with --output as a URI (here file://, through pyarrow like s3:// or gs://): Tune's
    storage, our
    plan, records and report go there; fitted models are cached locally. (Local --output: the quickstart smoke run.)"""
    store = f"file://{tmp_path}/store"
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "rllib_moeguide.tune",
            "--config",
            os.path.join(CONFIGS, "smoke.yaml"),
            "--output",
            store,
        ],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
        env=env,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "2 TERMINATED" in proc.stdout or proc.stdout.count("TERMINATED") >= 2
    assert f"tables and figures: {store}/smoke/report" in proc.stdout
    experiment = tmp_path / "store" / "smoke"
    assert (experiment / "sweep_plan.json").is_file() and (experiment / "report" / "final_per_trial.csv").is_file()
    assert (experiment / "report" / "final_extrinsic.md").is_file() and (
        experiment / "report" / "learning_curves.png"
    ).is_file()
    assert len(list(experiment.glob("*_seed0/episodes.csv"))) == 2  # each trial's records, through the storage
    # The MoE-GUIDE trial's config carries its fitted model; Tune's result lines name it instead of repeating it.
    moe_results = [
        json.loads(line) for line in next(experiment.glob("*MoE-GUIDE*/result.json")).read_text().splitlines()
    ]
    assert moe_results and all(
        r["config"]["_similarity_state"].endswith("not repeated in results>") for r in moe_results
    )
    # Both trials (ER-only and MoE-GUIDE share the fit settings) used one model, fitted on the driver and cached
    # locally.
    assert len(list((tmp_path / "cache" / "rllib_moeguide" / "model_cache").glob("*.pt"))) == 1
    # Quiet by default: no library routine lines, and our summary is the last thing printed.
    both = proc.stdout + proc.stderr
    assert (
        "on the new API stack" not in both
        and "Install gputil" not in both
        and "Checkpoint successfully created" not in both
    )
    closing = proc.stdout[proc.stdout.index("tables and figures: ") :]  # then the closing summary, last
    assert "== smoke: 2 trial(s) finished in " in closing and closing.strip().splitlines()[-1].startswith(
        "  trial logs  "
    )
    assert "MoE-GUIDE: fitting" in proc.stdout  # our own progress lines stay
    again = cli("rllib_moeguide.tune", "--config", os.path.join(CONFIGS, "smoke.yaml"), "--output", store)
    assert again.returncode == 2 and f"{store}/smoke holds a sweep already" in again.stderr
    (experiment / "report" / "final_per_trial.csv").unlink()
    report = cli("rllib_moeguide.report", f"{store}/smoke", "--final-episodes", "2")
    assert report.returncode == 0, report.stderr
    assert (
        f"written to {store}/smoke/report" in report.stdout
        and (experiment / "report" / "final_per_trial.csv").is_file()
    )


@pytest.mark.rllib
def test_compiled_trials_share_a_kernel_cache_under_the_output(tmp_path):
    if shutil.which("g++") is None and shutil.which("c++") is None:
        pytest.skip("torch.compile's CPU backend (inductor) needs a C++ compiler; none on PATH")
    sweep = write(
        tmp_path,
        """
        name: compiled
        stop_env_steps: 200
        base:
          environment: {env: Pendulum-v1}
          env_runners: {num_env_runners: 0}
          training: {num_steps_sampled_before_learning_starts: 64, train_batch_size_per_learner: 32}
          rl_module: {model_config: {fcnet_hiddens: [16], fcnet_activation: relu, head_fcnet_hiddens: []}}
          reporting: {min_sample_timesteps_per_iteration: 100}
          fast_path: {compile: true}
          moe_guide: {method: er}
    """,
    )
    out = tmp_path / "out"
    env = {
        k: v for k, v in os.environ.items() if k != "TORCHINDUCTOR_CACHE_DIR"
    }  # the CLI's choice, not an inherited one
    result = subprocess.run(
        [sys.executable, "-m", "rllib_moeguide.tune", "--config", sweep, "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env=env,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "torch.compile failed" not in result.stdout + result.stderr
    cache = out / "torch_compile_cache"
    assert cache.is_dir() and any(path.is_file() for path in cache.rglob("*"))


EXTENSION = os.path.join(ROOT, "tests", "data", "extension", "linear_model.py")
CUSTOM_MODEL_SWEEP = """
name: custom
stop_env_steps: 200
seeds: [0]
checkpoint_every: 1
max_failures: 0
imports: [{imports}]
base:
  environment: {{env: Swimmer-v5, env_config: {{max_episode_steps: 100}}}}
  env_runners: {{num_env_runners: 0}}
  training: {{num_steps_sampled_before_learning_starts: 100, train_batch_size_per_learner: 32}}
  rl_module: {{model_config: {{fcnet_hiddens: [32, 32], fcnet_activation: relu, head_fcnet_hiddens: []}}}}
  reporting: {{min_sample_timesteps_per_iteration: 100, min_time_s_per_iteration: 0}}
  moe_guide: {{method: moe_guide, demos: "shipped:Swimmer-v5", gap: 5, similarity_model: linear, bottleneck: 2,
              similarity_epochs: 100, l_min: 0.01, l_max: 0.5, pretrain_steps: 0}}
"""


def test_a_sweep_imports_a_users_similarity_model_and_trains_with_it(tmp_path, similarity_registry):
    """`imports:` in a sweep file: the driver validates and fits the user's model, every trial imports the file too."""
    shutil.copy(EXTENSION, tmp_path / "my_model.py")
    path = write(tmp_path, CUSTOM_MODEL_SWEEP.format(imports="my_model.py"))  # beside the sweep file
    spec = load_sweep(path)
    assert spec.trials[0]["imports"] == [str(tmp_path / "my_model.py")]
    proc = run("rllib_moeguide.tune", "--config", path, "--output", str(tmp_path / "out"), timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "fitting LinearAutoencoder on " in proc.stdout
    results = [json.loads(line) for line in open(next((tmp_path / "out" / "custom").glob("*/result.json")))]
    assert (
        results[-1]["moe_guide"]["env_steps"] >= 200 and results[-1]["moe_guide"]["num_r_sim_computed_lifetime"] >= 200
    )


@pytest.mark.parametrize(
    "imports, message",
    [
        ("missing.py", r"imports: file 'missing.py' does not exist \(looked for .*missing.py\)"),
        ("no_such_module_here", r"imports: 'no_such_module_here' failed to import: ModuleNotFoundError"),
        ("3", r"imports entries must be module names or .py file paths, got 3"),
    ],
)
def test_bad_imports_are_refused_before_ray_starts(tmp_path, imports, message, similarity_registry):
    with pytest.raises(SweepError, match=message):
        load_sweep(write(tmp_path, CUSTOM_MODEL_SWEEP.format(imports=imports)))


def test_a_similarity_model_nobody_imported_is_refused_with_the_registered_names(tmp_path, similarity_registry):
    text = CUSTOM_MODEL_SWEEP.format(imports="json").replace("similarity_model: linear", "similarity_model: quadratic")
    with pytest.raises(
        SweepError,
        match=r"similarity_model='quadratic'\): must be one of \['moe', 'ae', 'vae'.*\] \(the registered "
        r"similarity models; a model of your own: subclass SimilarityModel",
    ):
        load_sweep(write(tmp_path, text))
