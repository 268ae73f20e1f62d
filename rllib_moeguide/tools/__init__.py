"""Command-line tools around the method (no RL training):

* ``python -m rllib_moeguide.tools.calibrate`` -- suggested ``l_min`` / ``l_max`` from data;
* ``python -m rllib_moeguide.tools.landscape`` -- the loss / reward landscape over a 2-D projection;
* ``python -m rllib_moeguide.tools.quickstart`` -- a similarity model on a generated expert, in a minute;
* ``python -m rllib_moeguide.tools.gridworld`` -- the supplement's gridworld exploration studies.

The short forms ``python -m rllib_moeguide.calibrate`` / ``.inspect`` / ``.quickstart`` /
``.gridworld`` run the same commands (see :mod:`rllib_moeguide._compat`).
"""
