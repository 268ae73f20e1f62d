"""rllib_moeguide.log.quiet_mujoco: MuJoCo's warnings through logging, none about Gymnasium's model files."""

import logging
import subprocess
import sys
import textwrap

import mujoco

from rllib_moeguide import log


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
