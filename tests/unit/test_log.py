"""The package logger: library lines on the current stdout by default, and configurable like any logger."""

import logging
import subprocess
import sys
import textwrap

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
