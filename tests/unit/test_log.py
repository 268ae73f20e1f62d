"""The package logger: library lines on the current stdout by default, and configurable like any logger; MuJoCo's
warnings through logging (``quiet_mujoco``)."""

import logging
import subprocess
import sys
import textwrap

import mujoco

from rllib_moeguide import log
from rllib_moeguide.log import PACKAGE_LOGGER, get_logger


def test_lines_go_to_the_current_stdout_at_info(capsys):
    logger = get_logger("rllib_moeguide.tests.log")
    logger.info("MoE-GUIDE: a line")
    logger.debug("not shown")
    logger.warning("MoE-GUIDE: warning: shown too")
    assert capsys.readouterr().out == "MoE-GUIDE: a line\nMoE-GUIDE: warning: shown too\n"


def test_a_level_set_by_the_user_is_kept(capsys):
    package = logging.getLogger(PACKAGE_LOGGER)
    before = package.level
    try:
        package.setLevel(logging.WARNING)
        get_logger("rllib_moeguide.tests.log").info("hidden")
        get_logger("rllib_moeguide.tests.log").warning("kept")
        assert capsys.readouterr().out == "kept\n"
    finally:
        package.setLevel(before)


def test_a_library_line_is_logged_not_printed():
    """A fit's progress line reaches the user's own handler once the user takes over the package logger."""
    code = textwrap.dedent("""
        import logging, numpy as np
        records = []
        class Keep(logging.Handler):
            def emit(self, record):
                records.append(record.getMessage())
        package = logging.getLogger("rllib_moeguide")
        package.addHandler(Keep())             # configured before the package's first logger: no handler of its own
        from rllib_moeguide.similarity import Autoencoder
        Autoencoder(3).fit(np.zeros((8, 3), dtype="float32"), epochs=4, log_every=2)
        print(len(package.handlers), [r.split("  loss ")[0] for r in records])
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "1 ['[Autoencoder] epoch 2/4', '[Autoencoder] epoch 4/4']"


def test_a_tool_building_halfcheetah_writes_no_mujoco_log_and_prints_no_xml_deprecation(tmp_path):
    """Gymnasium's half_cheetah.xml sets a deprecated compiler attribute: MuJoCo printed a warning for each env built
    and appended it to MUJOCO_LOG.TXT in the working directory (a user's repository, each trial's directory)."""
    code = textwrap.dedent("""
        import gymnasium as gym
        import sys
        from rllib_moeguide.log import quiet_mujoco

        if sys.argv[1] == "quiet":
            quiet_mujoco()
        gym.make("HalfCheetah-v5").reset(seed=0)
    """)
    said = {}
    for mode in ("plain", "quiet"):
        cwd = tmp_path / mode
        cwd.mkdir()
        proc = subprocess.run([sys.executable, "-c", code, mode], cwd=cwd, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        said[mode] = (proc.stdout + proc.stderr, (cwd / "MUJOCO_LOG.TXT").exists())
    # Without it, MuJoCo says it and writes the file (if a MuJoCo release stops doing so, this test says why it passes).
    assert "settotalmass" in said["plain"][0] and said["plain"][1]
    assert "settotalmass" not in said["quiet"][0] and not said["quiet"][1]


def test_other_mujoco_warnings_still_reach_the_mujoco_logger(caplog):
    before = mujoco.get_mju_user_warning()
    try:
        log.quiet_mujoco()
        assert mujoco.get_mju_user_warning() is log._mujoco_warning
        with caplog.at_level(logging.WARNING, logger="mujoco"):
            log._mujoco_warning("Nan, Inf or huge value in QACC at DOF 0. The simulation is unstable.")
            log._mujoco_warning("compiler attribute 'settotalmass' is deprecated and will be removed")
        assert [r.getMessage() for r in caplog.records] == [
            "MuJoCo: Nan, Inf or huge value in QACC at DOF 0. The simulation is unstable."
        ]
    finally:
        mujoco.set_mju_user_warning(before)
