"""keep_freed_memory: full-batch epochs reuse freed memory instead of faulting it in again."""

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import resource, sys, numpy as np
    from rllib_moeguide.similarity import MixtureOfAutoencoders
    from rllib_moeguide.similarity.memory import keep_freed_memory
    x = np.random.default_rng(0).normal(size=(2000, 17)).astype("float32")
    epochs = int(sys.argv[1])
    MixtureOfAutoencoders(17, num_experts=4, bottleneck=7).fit(x, epochs=min(epochs, 10))  # warm up
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    MixtureOfAutoencoders(17, num_experts=4, bottleneck=7).fit(x, epochs=epochs)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    print(keep_freed_memory(), faults / epochs)
    """
)


def run(env_value, epochs):
    env = {"RLLIB_MOEGUIDE_MALLOPT": env_value, "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(epochs)], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    applied, faults_per_epoch = proc.stdout.split()
    return applied == "True", float(faults_per_epoch)


def test_fit_epochs_do_not_page_fault():
    applied, faults_per_epoch = run("1", epochs=50)
    assert applied
    # Without the tuning these machines show ~600-1,200 faults per epoch (2 MB activations); with it ~11 over 50
    # epochs (the first epochs' faults spread over the run).
    assert faults_per_epoch < 100


def test_opt_out():
    applied, _ = run("0", epochs=1)
    assert not applied
