"""State-only demonstrations: file I/O, checks, thinning, and generation by rollouts."""

from rllib_moeguide.demos.generate import Rollouts, rollout
from rllib_moeguide.demos.io import (
    DEMO_EXTENSIONS,
    DemoFormatError,
    Demonstrations,
    DemoSource,
    gap_from_paper_name,
    load_demos,
    read_provenance,
    resolve_demos,
)
from rllib_moeguide.demos.oscillator import SWIMMER_OSCILLATOR, OpenLoopOscillator

__all__ = [
    "Demonstrations",
    "DemoFormatError",
    "load_demos",
    "resolve_demos",
    "read_provenance",
    "DemoSource",
    "gap_from_paper_name",
    "DEMO_EXTENSIONS",
    "rollout",
    "Rollouts",
    "OpenLoopOscillator",
    "SWIMMER_OSCILLATOR",
]
