"""Module names of the package's first layout, still importable (and runnable with ``python -m``).

Checkpoints and Tune experiment state pickle classes and functions by module path:
``rllib_moeguide.algorithm.MoEGuide``, ``rllib_moeguide.tune_trial.MoEGuideTrial``, the
learner, RLModule, catalog and callback of a config... A run written before the layout of
``rllib/``, ``tune/`` and ``tools/`` must restore with today's code, and the short command
names (``python -m rllib_moeguide.calibrate``) keep working. Instead of a re-export file
per old name at the package root, :data:`OLD_MODULES` lists them once; ``import
rllib_moeguide`` installs a finder that serves each old name as a thin module forwarding
every attribute to its new home (so ``pickle`` finds the very same class) and, under
``python -m``, runs the new module's command.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types

__all__ = ["OLD_MODULES", "install"]

#: Old module name -> the module that holds its names now.
OLD_MODULES = {
    # RLlib glue (names that checkpoints and Tune state pickle).
    "rllib_moeguide.algorithm": "rllib_moeguide.rllib.sac",
    "rllib_moeguide.settings": "rllib_moeguide.rllib.section",
    "rllib_moeguide.model_cache": "rllib_moeguide.rllib.pieces",
    "rllib_moeguide.dqn": "rllib_moeguide.rllib.dqn",
    "rllib_moeguide.replay": "rllib_moeguide.rllib.replay.episode",
    "rllib_moeguide.flat_replay": "rllib_moeguide.rllib.replay.flat",
    "rllib_moeguide.sum_tree": "rllib_moeguide.rllib.replay.sum_tree",
    "rllib_moeguide.fast_training": "rllib_moeguide.rllib.fast.training",
    "rllib_moeguide.learner": "rllib_moeguide.rllib.fast.learner",
    "rllib_moeguide.module": "rllib_moeguide.rllib.fast.module",
    "rllib_moeguide.catalog": "rllib_moeguide.rllib.fast.catalog",
    "rllib_moeguide.envs.metrics": "rllib_moeguide.rllib.callbacks",
    # Tune.
    "rllib_moeguide.sweep": "rllib_moeguide.tune.sweep",
    "rllib_moeguide.tune_trial": "rllib_moeguide.tune.trial",
    "rllib_moeguide.report": "rllib_moeguide.tune.report",
    # Library parts of the tools.
    "rllib_moeguide.diagnostics": "rllib_moeguide.calibration",
    # Commands (python -m rllib_moeguide.<name>).
    "rllib_moeguide.calibrate": "rllib_moeguide.tools.calibrate",
    "rllib_moeguide.inspect": "rllib_moeguide.tools.landscape",
    "rllib_moeguide.inspect_landscape": "rllib_moeguide.tools.landscape",
    "rllib_moeguide.quickstart": "rllib_moeguide.tools.quickstart",
    "rllib_moeguide.render": "rllib_moeguide.tools.render",
    "rllib_moeguide.gridworld": "rllib_moeguide.tools.gridworld",
    "rllib_moeguide.gridworld.exploration": "rllib_moeguide.tools.gridworld.exploration",
    "rllib_moeguide.gridworld.landscape": "rllib_moeguide.tools.gridworld.landscape",
}


class _ForwardingLoader(importlib.abc.Loader):
    """Loads an old name as a module whose attributes are looked up in the new module."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec):
        return None  # the default: a fresh, empty module

    def exec_module(self, module: types.ModuleType) -> None:
        target = importlib.import_module(self.target)
        module.__doc__ = f"Old name of :mod:`{self.target}` (kept for checkpoints and commands); import that instead."
        module.__getattr__ = lambda name: getattr(target, name)  # PEP 562
        module.__dir__ = lambda: dir(target)
        module.__all__ = list(getattr(target, "__all__", ()))
        if hasattr(target, "__path__"):  # a package: its old submodule names are in OLD_MODULES too
            module.__path__ = []

    # ``python -m <old name>`` runs the new module's code (runpy asks the loader for it).
    def _command_spec(self):
        spec = importlib.util.find_spec(self.target)
        if spec.submodule_search_locations is not None:  # a package runs its __main__
            spec = importlib.util.find_spec(f"{self.target}.__main__")
        return spec

    def get_code(self, fullname: str):
        spec = self._command_spec()
        return spec.loader.get_code(spec.name)

    def is_package(self, fullname: str) -> bool:
        return False


class _OldNameFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        if fullname in OLD_MODULES:
            new = OLD_MODULES[fullname]
            loader = _ForwardingLoader(new)
            origin = None
            try:
                origin = loader._command_spec().origin  # what `python -m` reports as the script
            except (ImportError, AttributeError, ValueError):
                pass
            return importlib.util.spec_from_loader(fullname, loader, origin=origin)
        return None


def install() -> None:
    """Serve the old names (idempotent). Real modules always win: the finder comes last."""
    if not any(isinstance(finder, _OldNameFinder) for finder in sys.meta_path):
        sys.meta_path.append(_OldNameFinder())
