"""RLlib's SAC RLModule with a constant-time ``train()`` / ``eval()`` when the mode does not change.

RLlib's ``TorchRLModule`` calls ``self.train()`` at every ``forward_train`` (every
update) and ``self.eval()`` at every ``forward_exploration`` (every env step). torch's
``Module.train`` walks all ~80 submodules and sets an attribute on each, ~0.6 ms per
call here -- on a module that is almost always in that mode already (the Learner's copy
only trains, the EnvRunner's copy only acts). :class:`MoEGuideSACTorchRLModule` skips
the walk when the whole module was last set to the requested mode by itself; any other
change goes through torch's ``train`` as before. The inference-only copy (EnvRunners)
rests in eval mode, so that ``forward_exploration``'s ``eval()`` ... ``train()`` pair does
not toggle it twice per env step. No layer of SAC's networks behaves differently in the
two modes (no dropout, no batch norm), so the outputs are the same.

Caveat: a mode set directly on a *submodule* (``module.pi.eval()``) is not seen; set it on
the RLModule (``module.eval()``) instead, as RLlib itself does.
"""

from __future__ import annotations

from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule

__all__ = ["MoEGuideSACTorchRLModule"]


class MoEGuideSACTorchRLModule(DefaultSACTorchRLModule):
    """``DefaultSACTorchRLModule`` whose ``train(mode)`` returns at once if the module is in ``mode``."""

    def setup(self) -> None:
        super().setup()
        if self.inference_only:
            # The EnvRunner's copy only acts: at rest in eval mode, forward_exploration's
            # eval()/train() pair becomes two no-ops instead of two walks per env step.
            self.eval()

    def train(self, mode: bool = True):
        if self.__dict__.get("_moe_guide_mode") is mode and self.training is mode:
            return self
        super().train(mode)
        self.__dict__["_moe_guide_mode"] = mode
        return self
