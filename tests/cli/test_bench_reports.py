"""bench/ report scripts on a recorded sweep: ``--no-write`` prints and leaves the repository's bench/ alone."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

from .forked import run_forked

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RECORDED = os.path.join(ROOT, "tests", "data", "recorded_sweep")
RESULTS = os.path.join(ROOT, "bench", "RESULTS.md")


def _digest(path):
    with open(path, "rb") as handle:
        return hashlib.sha256(handle.read()).hexdigest()


def test_reproduction_no_write_writes_neither_the_report_directory_nor_results(tmp_path):
    experiment = tmp_path / "no_write_probe_sweep"
    shutil.copytree(RECORDED, experiment)
    name = f"no_write_probe_{os.getpid()}"
    before = _digest(RESULTS)
    try:
        proc = run_forked(
            os.path.join(ROOT, "bench", "reproduction.py"),
            str(experiment),
            "--name",
            name,
            "--every",
            "1000",
            "--no-write",
            timeout=300,
            cwd=ROOT,
        )
        created = os.path.exists(os.path.join(ROOT, "bench", name))
    finally:
        shutil.rmtree(os.path.join(ROOT, "bench", name), ignore_errors=True)  # a failing run must not leave it behind
    assert proc.returncode == 0, proc.stderr
    assert "| method / setting |" in proc.stdout  # the curve table is printed
    assert not created, "--no-write created bench/NAME/"
    assert _digest(RESULTS) == before, "--no-write changed bench/RESULTS.md"
    assert "written to" not in proc.stdout


def _bench_module(name):
    """bench/NAME.py as a module (bench/ is scripts, not a package: its own imports resolve from bench/)."""
    import importlib.util

    bench = os.path.join(ROOT, "bench")
    sys.path.insert(0, bench)
    try:
        spec = importlib.util.spec_from_file_location(f"{name}_under_test", os.path.join(bench, f"{name}.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(bench)
    return module


def _sparse_table():
    return _bench_module("sparse_table")


def test_sparse_goal_is_met_not_met_or_open_by_the_envs_still_to_finish():
    goal = _sparse_table().goal
    walker, cheetah, ant = (
        "rllib_moeguide/SparseWalker2d-v5",
        "rllib_moeguide/SparseHalfCheetah-v5",
        "rllib_moeguide/SparseAnt-v5",
    )
    assert "not decided yet (SparseHalfCheetah-v5 to finish)" in goal(
        {walker: ["ahead", "ahead"], cheetah: None, ant: ["within", "within"]}
    )
    assert "**met**" in goal({walker: ["ahead", "within"], cheetah: ["within", "ahead"], ant: ["within", "within"]})
    # one ahead, the others finished without: cannot be met any more
    assert "**not met**" in goal({walker: ["ahead", "ahead"], cheetah: ["within", "behind"], ant: ["within", "within"]})
    # nothing ahead yet but two envs still open: still possible
    line = goal({walker: ["within", "within"], cheetah: None, ant: None})
    assert "not decided yet" in line and line.endswith("ahead in none.")


def _guidance(*args, env=None):
    if env is None:  # forked from a pre-imported process (tests/cli/forked.py); its own environment: a subprocess
        return run_forked(os.path.join(ROOT, "bench", "guidance.py"), *args, timeout=600, cwd=ROOT)
    return subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench", "guidance.py"), *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env=env,
    )


def test_guidance_before_a_run_scores_a_sweep_files_band_on_reference_states(tmp_path):
    """--config: the band prepared as the sweep's driver would (here smoke.yaml's fixed thresholds), the reference rows
    only -- the demonstrations held still and run backwards among them -- and bench/RESULTS.md left alone."""
    before = _digest(RESULTS)
    proc = _guidance(
        "--config",
        os.path.join(ROOT, "tune_configs", "smoke.yaml"),
        "--random-episodes",
        "1",
        "--no-write",
        env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)},
    )  # the fit goes to a fresh model cache
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Swimmer-v5: l_min 0.01, l_max 0.1, steepness 20, scale 1; 1 MoE-GUIDE trial(s)" in proc.stdout
    rows = {
        line.split(" | ")[0].lstrip("| "): line.split(" | ")
        for line in proc.stdout.splitlines()
        if line.startswith("| ")
    }
    held_still = next(v for k, v in rows.items() if k.startswith("demonstration postures held still (velocities 0)"))
    backwards = next(
        v for k, v in rows.items() if k.startswith("demonstration postures run backwards (velocities negated)")
    )
    assert 0.0 <= float(held_still[3]) <= 1.0 and 0.0 <= float(backwards[3]) <= 1.0  # R_sim / step, scale 1
    assert any(k == "uniform-random policy" for k in rows)
    assert not any("_seed" in k for k in rows)  # no trained agent was rolled out
    assert list(tmp_path.glob("rllib_moeguide/model_cache/*.pt")), "the fit did not use the given model cache"
    assert _digest(RESULTS) == before


def test_guidance_takes_a_sweep_directory_or_a_sweep_file_and_says_which_options_need_which(tmp_path):
    neither = _guidance("--no-write")
    assert neither.returncode == 2 and "give a sweep directory or --config FILE" in neither.stderr
    both = _guidance(str(tmp_path), "--config", os.path.join(ROOT, "tune_configs", "smoke.yaml"))
    assert both.returncode == 2 and "give a sweep directory or --config FILE" in both.stderr
    also = _guidance("--config", os.path.join(ROOT, "tune_configs", "smoke.yaml"), "--also", str(tmp_path))
    assert also.returncode == 2 and "--also scores trained agents" in also.stderr
    missing = _guidance("--config", str(tmp_path / "nope.yaml"))
    assert missing.returncode == 2 and f"--config {str(tmp_path / 'nope.yaml')!r} does not exist" in missing.stderr
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    bad_file = _guidance("--config", str(broken), "--no-write")
    assert bad_file.returncode == 2 and "not valid YAML" in bad_file.stderr and "Traceback" not in bad_file.stderr
    env_without_config = _guidance(str(tmp_path), "--env", "Swimmer-v5")
    assert env_without_config.returncode == 2 and "--env goes with --config" in env_without_config.stderr


def test_guidance_before_a_run_scores_each_arms_own_band_and_only_the_arms_asked(tmp_path):
    """Two MoE-GUIDE arms with different bands (gap 5 / gap 25): a section each, on each arm's own demonstrations;
    --only keeps one; an unknown label and --only with a sweep directory are refused with what is allowed."""
    import yaml

    spec = yaml.safe_load(open(os.path.join(ROOT, "tune_configs", "smoke.yaml")))
    spec["variants"] = [
        {"label": "MoE-GUIDE", "moe_guide": {"method": "moe_guide"}},
        {"label": "MoE-GUIDE, gap 25", "moe_guide": {"method": "moe_guide", "gap": 25}},
    ]
    path = tmp_path / "two_bands.yaml"
    path.write_text(yaml.safe_dump(spec))
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    both = _guidance("--config", str(path), "--random-episodes", "1", "--no-write", env=env)
    assert both.returncode == 0, both.stderr[-3000:]
    headers = [line for line in both.stdout.splitlines() if "MoE-GUIDE trial(s), one similarity model" in line]
    assert [h.split(": l_min")[0] for h in headers] == ["Swimmer-v5: 'MoE-GUIDE'", "Swimmer-v5: 'MoE-GUIDE, gap 25'"]
    fitted = [line for line in both.stdout.splitlines() if line.startswith("| demonstration: fitted states")]
    assert [f.split("(")[1].split(")")[0] for f in fitted] == ["200", "40"]  # each arm's own demonstrations
    one = _guidance(
        "--config", str(path), "--only", "MoE-GUIDE, gap 25", "--random-episodes", "1", "--no-write", env=env
    )
    assert one.returncode == 0, one.stderr[-3000:]
    assert "Swimmer-v5: l_min" in one.stdout and "'MoE-GUIDE'" not in one.stdout  # one band: no arm names needed
    unknown = _guidance("--config", str(path), "--only", "MoE-GUIDE, gap 7", "--no-write", env=env)
    assert unknown.returncode == 2 and "--only 'MoE-GUIDE, gap 7': no variant has this label" in unknown.stderr
    assert "'MoE-GUIDE, gap 25'" in unknown.stderr
    with_dir = _guidance(str(tmp_path), "--only", "MoE-GUIDE")
    assert with_dir.returncode == 2 and "--only goes with --config" in with_dir.stderr


def test_guidance_before_a_run_names_the_envs_it_could_score():
    proc = _guidance("--config", os.path.join(ROOT, "tune_configs", "smoke.yaml"), "--env", "Hopper-v5", "--no-write")
    assert proc.returncode == 2
    assert (
        "--env 'Hopper-v5': no MoE-GUIDE trial runs on this env; the MoE-GUIDE trials' envs: ['Swimmer-v5']"
        in proc.stderr
    )


def test_trial_threads_times_each_iteration_per_thousand_env_steps_it_sampled():
    """Iterations 1-3 are warm-up; an iteration that sampled 2,000 env steps in 40 s is 20 s per 1k, not 40."""
    trial_threads = _bench_module("trial_threads")
    lifetime = [1000, 2000, 3000, 4000, 6000, 6000, 7000]  # iteration 6 sampled nothing (skipped)
    seconds = [5.0, 9.0, 9.0, 21.0, 40.0, 3.0, 19.0]
    results = [
        {"training_iteration": i + 1, "time_this_iter_s": t, "env_runners": {"num_env_steps_sampled_lifetime": n}}
        for i, (t, n) in enumerate(zip(seconds, lifetime))
    ]
    assert trial_threads.seconds_per_1k(results) == [21.0, 20.0, 19.0]


def test_trial_threads_refuses_a_budget_outside_the_sweep_files_range_before_running_anything():
    proc = subprocess.run(
        [sys.executable, os.path.join(ROOT, "bench", "trial_threads.py"), "--budget", "0.01", "--no-write"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=ROOT),
    )
    assert proc.returncode == 2
    assert "--budget 0.01 gives 1,000 env steps per run (100,000 in" in proc.stderr
    assert "allowed: 4,000 (at least 4 iterations of 1,000) to 300,000" in proc.stderr


def _kept_trial(
    trials, arm, seed, steps, env="rllib_moeguide/SparseAnt-v5", prefix="aaaaa", seconds_per_iteration=None
):
    """A trial as tune.keep leaves it: params.json (the sweep's trial) and result.json (the curve columns, and Tune's
    timing if ``seconds_per_iteration``)."""
    timing = {} if seconds_per_iteration is None else {"time_this_iter_s": seconds_per_iteration}
    trial = trials / f"{prefix}_00000_{env.split('/')[-1]}_{arm}_seed{seed}"
    trial.mkdir(parents=True)
    (trial / "params.json").write_text(
        json.dumps(
            {
                "final_episodes": 20,
                "trial": {"label": arm, "sections": {"environment": {"env": env}, "debugging": {"seed": seed}}},
            }
        )
    )
    (trial / "result.json").write_text(
        "".join(
            json.dumps(
                {"training_iteration": i, **timing, "env_runners": {"num_env_steps_sampled_lifetime": steps * i // 3}}
            )
            + "\n"
            for i in (1, 2, 3)
        )
    )
    return trial


def test_longer_run_before_all_six_says_what_is_kept_and_the_next_command_and_prints_no_figure(tmp_path, capsys):
    longer = _bench_module("sparse_ant_longer")
    trials, report = tmp_path / "trials", tmp_path / "report"
    _kept_trial(trials, "MoE-GUIDE", 0, 300_000, prefix="fff7c")
    _kept_trial(trials, "ER-only", 0, 300_000, prefix="8498a", seconds_per_iteration=2400.0)
    _kept_trial(trials, "MoE-GUIDE", 1, 120_000, prefix="1234a")  # kept with --partial by mistake
    before = _digest(RESULTS)
    assert longer.main(["--trials", str(trials), "--report", str(report)]) == 0
    out = capsys.readouterr().out
    assert "2 of 6 pre-registered trials kept at 300,000 env steps" in out
    assert "ER-only seed 0: kept -- 8498a_00000_SparseAnt-v5_ER-only_seed0 (2 h 0 min of training iterations)" in out
    assert "MoE-GUIDE seed 0: kept -- fff7c_00000_SparseAnt-v5_MoE-GUIDE_seed0 (no timing kept)" in out
    assert "MoE-GUIDE seed 1: kept SHORT of the plan (120,000 env steps; rerun it whole)" in out
    assert "ER-only seed 2: not run yet" in out
    assert "next: MoE-GUIDE seed 1" in out
    assert "--only MoE-GUIDE --seeds 1 --budget 3 --cpus-per-trial 2 --output results/sparse-ant-300k-moe-s1" in out
    assert (
        "python -m rllib_moeguide.tune.keep results/sparse-ant-300k-moe-s1/sparse_reduced "
        f"{os.path.relpath(trials, ROOT)} "
        "--planned 300000"
    ) in out  # keeps into the --trials given
    assert "Verdict" not in out and "|" not in out  # no table, no figure
    assert not report.exists() and _digest(RESULTS) == before


def test_longer_run_refuses_trials_outside_the_plan_and_a_missing_report(tmp_path, capsys):
    longer = _bench_module("sparse_ant_longer")
    trials = tmp_path / "trials"
    _kept_trial(trials, "MoE-GUIDE", 3, 300_000)
    assert longer.main(["--trials", str(trials)]) == 2
    assert (
        "MoE-GUIDE seed 3 on rllib_moeguide/SparseAnt-v5 is not one of the pre-registered trials"
        in capsys.readouterr().err
    )
    shutil.rmtree(trials)
    _kept_trial(trials, "ER-only", 0, 300_000, prefix="aaaaa")
    _kept_trial(trials, "ER-only", 0, 300_000, prefix="bbbbb")
    assert longer.main(["--trials", str(trials)]) == 2
    assert "ER-only seed 0 is kept twice" in capsys.readouterr().err
    shutil.rmtree(trials)
    for i, (arm, seed) in enumerate(longer.PLAN):
        _kept_trial(trials, arm, seed, 300_000, prefix=f"{i}abcd")
    assert longer.main(["--trials", str(trials), "--report", str(tmp_path / "report"), "--no-write"]) == 2
    err = capsys.readouterr().err
    assert "final_per_trial.csv does not exist; write the report first: python bench/reproduction.py" in err
    assert f"reproduction.py {os.path.relpath(trials, ROOT)} --name sparse_ant_300k" in err  # the --trials given
    assert "--planned 300000 --final-episodes 20" in err


def test_longer_run_table_gives_the_pre_registered_verdict_at_300k_and_at_100k():
    import pandas as pd

    longer = _bench_module("sparse_ant_longer")

    def rows(er, moe):
        return pd.DataFrame(
            [
                {
                    "row": arm,
                    "seed": s,
                    "final_checkpoints": v,
                    "final_intrinsic": 10.0,
                    "final_falls": 0.5,
                    "furthest_x_progress": 4.0 + s,
                    "episodes_with_checkpoints": int(v > 0),
                }
                for arm, values in (("ER-only", er), ("MoE-GUIDE", moe))
                for s, v in enumerate(values)
            ]
        )

    markdown, at_300k, at_100k = longer.table(
        rows([0.0, 0.1, 0.2], [1.0, 1.2, 1.4]), rows([0.0, 0.0, 0.3], [0.1, 0.0, 0.2])
    )
    assert (at_300k, at_100k) == ("ahead", "within")
    moe_line = next(line for line in markdown.splitlines() if line.startswith("| MoE-GUIDE |"))
    assert "**1.20 ± 0.20**" in moe_line and "| 0.10 ± 0.10 |" in moe_line and "| 3 of 3 |" in moe_line
    assert "| 50.0 ± 0.0 % | – | – | 6.0 |" in moe_line  # no length / x columns in these rows: dashes, not an error
    with_x = rows([0.0, 0.1, 0.2], [1.0, 1.2, 1.4]).assign(
        final_x_progress=[1.0, 2.0, 3.0] * 2, final_length=[400.0] * 6
    )
    moe_line = next(
        line
        for line in longer.table(with_x, rows([0.0] * 3, [0.0] * 3))[0].splitlines()
        if line.startswith("| MoE-GUIDE |")
    )
    assert "| 50.0 ± 0.0 % | 400 ± 0 | 2.00 ± 1.00 | 6.0 |" in moe_line
    er_line = next(line for line in markdown.splitlines() if line.startswith("| ER-only |"))
    assert "| – |" in er_line and "| 2 of 3 |" in er_line  # no Σ R_sim for ER-only; seed 0 never reached one


def test_write_table_writes_the_table_figure_section_and_readme_block_and_keeps_the_other_sections(tmp_path, capsys):
    """bench/results.py's write_table, which the three table scripts end with: table.md, the figure, the section in its
    experiment's page (the rest of the page kept; a new page made for a new section) and the index, and, only when
    asked, the docs' block (the rest of README kept), with links made relative to each page."""
    results = _bench_module("results")
    bench = tmp_path / "bench"
    (bench / "other").mkdir(parents=True)
    results.RESULTS = str(bench / "RESULTS.md")
    (bench / "other" / "README.md").write_text(
        "# Other\n\nby hand\n\n<!-- bench:other -->\n## other\n\nkept\n<!-- /bench:other -->\n"
    )
    (tmp_path / "README.md").write_text("intro\n<!-- t-table -->\nold\n<!-- /t-table -->\nrest\n")
    plotted = []

    results.write_table(str(bench / "t"), "| a |\n| [x](../t/x.csv) |", "t table", "body\n\n| a |", plot=plotted.append)
    assert (bench / "t" / "table.md").read_text() == "| a |\n| [x](../t/x.csv) |\n"
    assert plotted == [str(bench / "t" / "learning_curves.png")]
    page = (bench / "t_table" / "README.md").read_text()  # a new section: a new page, named after it
    assert page.startswith("# Run `t_table`\n") and "<!-- bench:t table -->\n## t table\n" in page
    assert "body\n\n| a |\n<!-- /bench:t table -->" in page
    assert "## other\n\nkept" in (bench / "other" / "README.md").read_text()  # the other page is left as it was
    assert "old" in (tmp_path / "README.md").read_text()  # no readme= : README untouched
    index = (bench / "RESULTS.md").read_text()
    assert "| [Other](other/README.md) | other (" not in index  # its section has no date stamp: listed without it
    assert "| [Other](other/README.md) | – |" in index and "| [Run `t_table`](t_table/README.md) | t table (" in index

    # By hand, the section is moved into the page of its experiment: it is rewritten there from now on.
    (bench / "other" / "README.md").write_text(
        (bench / "other" / "README.md").read_text() + "\n" + page.split("\n", 4)[4]
    )
    (bench / "t_table" / "README.md").unlink()
    results.write_table(
        str(bench / "t"), "| b |\n| [x](../t/x.csv) |", "t table", "new body [x](../t/x.csv)", readme="t-table"
    )
    readme = (tmp_path / "README.md").read_text()
    assert (
        readme == "intro\n<!-- t-table -->\n| b |\n| [x](bench/t/x.csv) |\n<!-- /t-table -->\nrest\n"
    )  # links from README
    text = (bench / "other" / "README.md").read_text()
    assert not (bench / "t_table" / "README.md").exists()
    assert text.count("<!-- bench:t table -->") == 1 and "new body" in text and "body\n\n| a |" not in text
    assert "new body [x](../t/x.csv)" in text  # links written for bench/<dir>/ made relative to the page
    assert "by hand" in text and "## other\n\nkept" in text
    assert "written to README.md" in capsys.readouterr().out
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "results.md").write_text("<!-- t-table -->\n<!-- /t-table -->\n")
    results.write_table(
        str(bench / "t"), "| c |\n| [x](../t/x.csv#top) [y](https://e.org/a) |", "t table", "b", readme="t-table"
    )
    assert (
        "| [x](bench/t/x.csv#top) [y](https://e.org/a) |" in (tmp_path / "README.md").read_text()
    )  # every page holding it,
    assert (
        "| [x](../bench/t/x.csv#top) [y](https://e.org/a) |" in (tmp_path / "docs" / "results.md").read_text()
    )  # relinked


def test_sections_go_to_their_experiments_page():
    results = _bench_module("results")
    assert results.section_page("reproduction (reduced_hopper)") == "reduced_hopper"
    assert results.section_page("behaviour (repro_swimmer)") == "repro_swimmer"
    assert results.section_page("guidance (reduced: Walker2d-v5)") == "reduced_walker2d"
    assert results.section_page("guidance (sparse_reduced: rllib_moeguide/SparseAnt-v5)") == "sparse_reduced_ant"
    assert results.section_page("throughput vs Stable-Baselines3, 1 thread(s)") == "speed"
    assert results.section_page("ablations") == "ablations"
    assert results.section_page("update step profile") == "update_step_variants"
    # one GEMM section per kind of CPU (bench/update_step.py --part gemm), all on the gemm page
    assert results.section_page("GEMM libraries (AuthenticAMD, AVX2)") == "gemm"
    assert results.section_page("guidance (ablations before a run: HalfCheetah-v5)") == "ablations"
    assert results.section_page("something new") == "something_new"


def _ablation_rows(values: dict):
    """Per-trial rows as bench/ablations.py reads them: arm -> (env, [final extrinsic per seed])."""
    import pandas as pd

    return pd.DataFrame(
        [
            {
                "row": arm,
                "env": env,
                "seed": s,
                "final_extrinsic": v,
                "final_intrinsic": 100.0 if arm != "ER-only" else None,
                "source": "reduced_halfcheetah" if arm in ("ER-only", "MoE-GUIDE") else "ablations_halfcheetah",
            }
            for arm, (env, per_seed) in values.items()
            for s, v in enumerate(per_seed)
        ]
    )


def test_ablation_table_gives_both_pre_registered_verdicts_and_waits_for_three_seeds():
    ablations = _bench_module("ablations")
    env = "HalfCheetah-v5"
    rows = _ablation_rows(
        {
            "ER-only": (env, [4000, 4100, 4200]),
            "MoE-GUIDE": (env, [5000, 5100, 5200]),
            "MoE-GUIDE, 1 demonstration": (env, [4950, 5050, 5150]),  # ahead of ER-only, within the default
            "MoE-GUIDE, gap 25": (env, [4000, 4100, 4300]),  # within ER-only, behind the default: lost
            "ER+RND": (env, [4000, 4100]),
        }
    )  # two seeds in: no verdict yet
    table = ablations.table_for(env, rows)
    lines = {line.split(" | ")[0][2:]: line for line in table if line.startswith("| ")}
    own, reference = "[ablations_halfcheetah](../ablations_halfcheetah/final_per_trial.csv)", "reduced_halfcheetah"
    assert lines["MoE-GUIDE, 1 demonstration"].endswith(f"| 5050.0 ± 100.0 | 100.0 ± 0.0 | ahead | kept | {own} |")
    assert lines["MoE-GUIDE, gap 25"].endswith(f"| within | lost | {own} |")
    assert "4050.0 ± 70.7 (n=2)" in lines["ER+RND"] and lines["ER+RND"].endswith(
        f"| waits for 3 seeds | waits for 3 seeds | {own} |"
    )
    assert "| – (its RND bonus: 100.0 ± 0.0) |" in lines["ER+RND"]  # not shown as a similarity reward
    assert "| not run yet |" in lines["ER+ICM"] and lines["ER+ICM"].endswith("| – |")  # no trial, no link
    assert lines["MoE-GUIDE"].endswith(f"| ahead | — | [{reference}](../{reference}/final_per_trial.csv) |")
    assert table[-1] == (
        "Learning curves (each arm, mean ± std over seeds 0–2): "
        "[learning_curves_halfcheetah.png](../ablations/learning_curves_halfcheetah.png)"
    )


def test_ablation_hypotheses_hold_fail_or_wait_by_the_pre_registered_rules():

    ablations = _bench_module("ablations")
    hc, sw = "HalfCheetah-v5", "Swimmer-v5"
    ahead, level = [5000, 5100, 5200], [4000, 4100, 4200]
    half = {
        "ER-only": (hc, level),
        "MoE-GUIDE": (hc, ahead),
        "MoE-GUIDE, 1 demonstration": (hc, ahead),
        "MoE-GUIDE, gap 25": (hc, ahead),
        "ER+RND": (hc, level),
        "ER+ICM": (hc, [4100, 4200, 4300]),
        "MoE-GUIDE, paper thresholds": (hc, [5300, 5400, 5500]),
        "MoE-GUIDE, imperfect expert": (hc, [300, 400, 500]),
    }  # behind ER-only, and below its expert's 489.5
    swimmer = {
        "ER-only": (sw, [40, 50, 60]),
        "MoE-GUIDE": (sw, [320, 330, 340]),
        "MoE-GUIDE, gap 25": (sw, [300, 310, 320]),
        "MoE-GUIDE, gap 100": (sw, [50, 60, 70]),
    }  # within ER-only: H1 fails on it
    lines = ablations.hypotheses({hc: _ablation_rows(half), sw: _ablation_rows(swimmer)})
    by = {line.split(":")[0].strip("- *"): line for line in lines}
    assert "Swimmer MoE-GUIDE, gap 100 vs ER-only: within" in by["H1"]
    assert "HalfCheetah MoE-GUIDE, 1 demonstration vs ER-only: ahead" in by["H1"]
    assert ": waits; HalfCheetah waits, Swimmer waits (" in by["H2"]  # no velocity arm in yet
    assert (
        ": fails; HalfCheetah fails, Swimmer waits (" in by["H3"]
        and "HalfCheetah MoE-GUIDE, imperfect expert vs ER-only: behind" in by["H3"]
    )  # one decided failure fails it although Swimmer's arm is not in
    assert ": fails; HalfCheetah holds, Swimmer fails (" in by["H1"]
    assert ": holds (" in by["H5"] and "HalfCheetah MoE-GUIDE vs ER+RND: ahead" in by["H5"]
    assert ": fails (" in by["H6"] and "HalfCheetah MoE-GUIDE vs MoE-GUIDE, paper thresholds: behind" in by["H6"]


def test_learning_curves_draw_every_arm_in_its_own_style_past_ten_arms(tmp_path, monkeypatch):
    """HalfCheetah's ablation figure has 11 arms: the 11th (ER+ICM) was once drawn in the 1st's (ER-only's) colour."""
    import matplotlib

    matplotlib.use("Agg")
    import pandas as pd
    from matplotlib.colors import to_hex
    from matplotlib.figure import Figure

    reduced_table = _bench_module("reduced_table")
    arms = [f"arm {i}" for i in range(12)]
    episodes = pd.DataFrame(
        [
            {"method": arm, "trial": f"{arm} seed0", "env_steps": step, "return": float(i)}
            for i, arm in enumerate(arms)
            for step in range(1000, 10_001, 1000)
        ]
    )
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *args, **kwargs: drawn.append(fig))
    reduced_table.plot_arms(
        {"Swimmer-v5": episodes},
        "return",
        str(tmp_path / "curves.png"),
        envs=["Swimmer-v5"],
        arms=arms,
        ylabel="return",
        title="t",
        budget=10_000,
    )
    (ax,) = drawn[0].axes
    styles = [(to_hex(line.get_color()), line.get_linestyle()) for line in ax.get_lines()]  # "C10" is "C0"
    assert len(styles) == 12 and len(set(styles)) == 12, styles
    legend = ax.get_legend()
    assert [text.get_text() for text in legend.get_texts()] == arms
    assert [(to_hex(h.get_color()), h.get_linestyle()) for h in legend.legend_handles] == styles  # which is which
