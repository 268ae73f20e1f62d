"""``python -m rllib_moeguide.inspect`` (implemented in :mod:`rllib_moeguide.inspect_landscape`).

The module has this name for the command line only; import ``inspect_landscape`` in code
(an in-package ``inspect`` never shadows the standard library: imports are absolute).
"""

import sys

from rllib_moeguide.inspect_landscape import main

if __name__ == "__main__":
    sys.exit(main())
