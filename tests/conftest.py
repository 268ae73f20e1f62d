"""Fixtures shared by every test directory."""

import pytest


@pytest.fixture
def similarity_registry():
    """Leave the similarity-model registry as the test found it: a model a test registers (a user's model file) is gone
    afterwards, so another test may register the same name from another file."""
    from rllib_moeguide.similarity import SimilarityModel

    by_name, by_class = dict(SimilarityModel._by_name), dict(SimilarityModel._registry)
    yield SimilarityModel
    SimilarityModel._by_name.clear()
    SimilarityModel._by_name.update(by_name)
    SimilarityModel._registry.clear()
    SimilarityModel._registry.update(by_class)
