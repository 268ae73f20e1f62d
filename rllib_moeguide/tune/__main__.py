"""``python -m rllib_moeguide.tune``: see :mod:`rllib_moeguide.tune.cli`."""

import sys

from rllib_moeguide.tune.cli import main

sys.exit(main())
