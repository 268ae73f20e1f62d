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
