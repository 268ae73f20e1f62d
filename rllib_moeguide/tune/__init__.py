"""Ray Tune sweeps of the paper's experiments.

* ``python -m rllib_moeguide.tune --config FILE`` (:mod:`.cli`): validate, expand and run a
  sweep file of ``tune_configs/``;
* :mod:`.sweep` -- sweep YAML -> validated, expanded trials -> ``MoEGuideConfig`` objects;
* :mod:`.trial` -- the Tune trainable (one ``MoEGuide`` per expanded trial);
* :mod:`.report` -- tables and figures of a sweep directory (``python -m rllib_moeguide.tune.report DIR``).

Importing this package imports nothing else (so ``python -m rllib_moeguide.tune.report`` runs cleanly).
"""
