"""bench/ report scripts on a recorded sweep: ``--no-write`` prints and leaves the repository's bench/ alone."""

import hashlib
import os
import shutil
import subprocess
import sys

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
        proc = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "reproduction.py"), str(experiment), "--name", name,
                               "--every", "1000", "--no-write"], capture_output=True, text=True, timeout=300, cwd=ROOT)
        created = os.path.exists(os.path.join(ROOT, "bench", name))
    finally:
        shutil.rmtree(os.path.join(ROOT, "bench", name), ignore_errors=True)  # a failing run must not leave it behind
    assert proc.returncode == 0, proc.stderr
    assert "| method / setting |" in proc.stdout  # the curve table is printed
    assert not created, "--no-write created bench/NAME/"
    assert _digest(RESULTS) == before, "--no-write changed bench/RESULTS.md"
    assert "written to" not in proc.stdout


def _sparse_table():
    """bench/sparse_table.py as a module (bench/ is scripts, not a package: its own imports resolve from bench/)."""
    import importlib.util

    bench = os.path.join(ROOT, "bench")
    sys.path.insert(0, bench)
    try:
        spec = importlib.util.spec_from_file_location("sparse_table_under_test", os.path.join(bench, "sparse_table.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(bench)
    return module


def test_sparse_goal_is_met_not_met_or_open_by_the_envs_still_to_finish():
    goal = _sparse_table().goal
    walker, cheetah, ant = "rllib_moeguide/SparseWalker2d-v5", "rllib_moeguide/SparseHalfCheetah-v5", "rllib_moeguide/SparseAnt-v5"
    assert "not decided yet (SparseHalfCheetah-v5 to finish)" in goal({walker: ["ahead", "ahead"], cheetah: None, ant: ["within", "within"]})
    assert "**met**" in goal({walker: ["ahead", "within"], cheetah: ["within", "ahead"], ant: ["within", "within"]})
    # one ahead, the others finished without: cannot be met any more
    assert "**not met**" in goal({walker: ["ahead", "ahead"], cheetah: ["within", "behind"], ant: ["within", "within"]})
    # nothing ahead yet but two envs still open: still possible
    line = goal({walker: ["within", "within"], cheetah: None, ant: None})
    assert "not decided yet" in line and line.endswith("ahead in none.")
