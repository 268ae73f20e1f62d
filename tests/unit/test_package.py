"""What `import rllib_moeguide` does: registers the envs, imports neither Ray nor torch; the layout's import rules."""

import ast
import os
import subprocess
import sys

import pytest

from rllib_moeguide.checks import is_int, is_number

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE = os.path.join(ROOT, "rllib_moeguide")


def test_import_registers_the_envs_without_ray():
    code = (
        "import sys, gymnasium as gym, rllib_moeguide\n"
        "assert 'ray' not in sys.modules and 'torch' not in sys.modules, sorted(m for m in sys.modules if "
        "m.split('.')[0] in ('ray', 'torch'))\n"
        "assert 'gymnasium_robotics' not in sys.modules  # the mazes import it on gym.make only\n"
        "assert gym.make('rllib_moeguide/PointMaze_UMaze-v0').reset(seed=0)[0].shape == (6,)\n"
        "env = gym.make('rllib_moeguide/SparseAnt-v5')\n"
        "obs, _ = env.reset(seed=0)\n"
        "gym.make('rllib_moeguide/GridWorld-v0').reset(seed=0)\n"
        "assert 'ray' not in sys.modules\n"
        "print(obs.shape)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "(105,)"


def _module_level_imports(path):
    """Top-level modules imported at module level (not inside functions) by a source file."""
    tree = ast.parse(open(path).read())
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize(
    "layer", ["similarity", "rewards.py", "demos", "envs", "intrinsic", "calibration.py", "checks.py"]
)
def test_the_core_imports_no_ray_at_module_level(layer):
    where = os.path.join(PACKAGE, layer)
    files = (
        [where]
        if where.endswith(".py")
        else [os.path.join(d, f) for d, _, fs in os.walk(where) for f in fs if f.endswith(".py")]
    )
    offenders = [f for f in files if "ray" in _module_level_imports(f)]
    assert files and not offenders


def _package_imports(path):
    tree = ast.parse(open(path).read())
    return {
        node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rllib_moeguide")
    } | {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
        if alias.name.startswith("rllib_moeguide")
    }


def test_arrows_point_down():
    """The core never imports rllib/, tune/ or tools/; rllib/ never imports tune/ or tools/."""
    above = {
        "core": ("rllib_moeguide.rllib", "rllib_moeguide.tune", "rllib_moeguide.tools"),
        "rllib": ("rllib_moeguide.tune", "rllib_moeguide.tools"),
    }
    wrong = []
    for directory, _, files in os.walk(PACKAGE):
        for name in files:
            if not name.endswith(".py"):
                continue
            path = os.path.join(directory, name)
            rel = os.path.relpath(path, PACKAGE)
            if rel in ("__init__.py", "_compat.py"):  # the package's face and the old-name table
                continue
            layer = rel.split(os.sep)[0]
            if layer in ("tune", "tools"):
                continue
            forbidden = above["rllib" if layer == "rllib" else "core"]
            wrong += [f"{rel} -> {module}" for module in _package_imports(path) if module.startswith(forbidden)]
    assert not wrong


@pytest.mark.parametrize(
    "value, expected", [(3, True), (0, True), (True, False), (3.0, False), ("3", False), (None, False)]
)
def test_is_int_refuses_bools_and_floats(value, expected):
    import numpy as np

    assert is_int(value) is expected
    if expected:
        assert is_int(np.int64(value)) and not is_int(value, minimum=value + 1)


def test_is_number():
    import numpy as np

    assert is_number(0.5) and is_number(2) and is_number(np.float32(1.5))
    assert not is_number(True) and not is_number("1") and not is_number(float("nan")) and not is_number(float("inf"))
    assert is_number(float("inf"), finite=False)
    assert not is_number(0.0, positive=True) and is_number(1e-9, positive=True)
    assert is_number(0.5, low=0, high=1) and not is_number(1.0, low=0, high=1) and not is_number(0.0, low=0, high=1)


def test_the_test_command_fails_when_no_test_ran_and_on_a_bad_worker_count(tmp_path):
    """ci/pytest.sh (what `make test` and CI run): pytest's exit 5 (no tests collected) is a failure, spread over
    workers or not; a bad PYTEST_WORKERS is refused before pytest starts."""
    (tmp_path / "test_nothing.py").write_text("def helper():\n    pass\n")
    script = os.path.join(ROOT, "ci", "pytest.sh")
    for workers in ("0", "2"):
        proc = subprocess.run(
            ["bash", script, sys.executable, str(tmp_path), "-p", "no:cacheprovider"],
            capture_output=True,
            text=True,
            timeout=120,
            env=dict(os.environ, PYTEST_WORKERS=workers),
            cwd=tmp_path,
        )
        assert proc.returncode == 1 and "collected no tests (exit 5) -- failing" in proc.stderr, (
            workers,
            proc.stdout,
            proc.stderr,
        )
    bad = subprocess.run(
        ["bash", script, sys.executable],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, PYTEST_WORKERS="two"),
        cwd=tmp_path,
    )
    assert bad.returncode == 2 and "PYTEST_WORKERS=two" in bad.stderr
