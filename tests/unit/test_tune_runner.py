"""The sweep runner's names that sweeps already on disk depend on."""

import pickle


def test_sweeps_started_before_the_runner_split_still_find_their_trial_name_creator():
    # Tune pickles `trial_name_creator` by reference into OUTPUT/NAME/tuner.pkl; sweeps started before tune/runner.py
    # existed name rllib_moeguide.tune.cli._trial_name, and `--resume` unpickles it (protocol 0 GLOBAL: module, name).
    from rllib_moeguide.tune import runner

    creator = pickle.loads(b"crllib_moeguide.tune.cli\n_trial_name\n.")
    assert creator is runner._trial_name
    # ... and what new sweeps pickle is the runner's own
    assert pickle.loads(pickle.dumps(runner._trial_name)) is runner._trial_name
    assert runner._trial_name.__module__ == "rllib_moeguide.tune.runner"
