"""The loss-landscape projection of `python -m rllib_moeguide.tools.landscape`."""

import numpy as np

from rllib_moeguide.similarity import Autoencoder
from rllib_moeguide.tools.landscape import project


def test_projection_is_two_dimensional_and_centred_on_the_demos():
    rng = np.random.default_rng(0)
    demos = rng.normal(size=(300, 6)).astype(np.float32) * [5, 1, 1, 1, 1, 0.1]
    model = Autoencoder(6, bottleneck=2).fit(demos, epochs=5)
    demo_xy, other_xy = project(model, demos, rng.normal(size=(50, 6)).astype(np.float32))
    assert demo_xy.shape == (300, 2) and other_xy.shape == (50, 2)
    np.testing.assert_allclose(demo_xy.mean(axis=0), 0.0, atol=1e-4)
    assert demo_xy[:, 0].var() >= demo_xy[:, 1].var()  # first component has the most variance
