"""The fast path: RLlib's SAC maths at 4-5x its speed on CPU (``fast_path(...)`` of ``MoEGuideConfig``).

* :mod:`.training` -- the training step: sample, store flat, update from index batches;
* :mod:`.learner` -- ``MoEGuideSACTorchLearner``: SAC's loss with a cheaper update;
* :mod:`.module` -- the SAC RLModule with constant-time ``train()`` / ``eval()``;
* :mod:`.catalog` -- the paper's SAC networks (critic on concat(obs, action)).
"""
