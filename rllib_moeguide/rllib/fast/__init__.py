"""The fast path: RLlib's SAC maths at 4-5x its speed on CPU (``fast_path(...)`` of ``MoEGuideConfig``).

* :mod:`.training` -- the training step: sample, store flat, update from index batches;
* :mod:`.learner` -- ``MoEGuideSACTorchLearner``: SAC's loss with a cheaper update;
* :mod:`.loss` -- SAC's twin-Q loss terms, one pure function (the eager and the compiled update call it);
* :mod:`.compiled` -- the update as one ``torch.compile``-d function (``fast_path(compile=True)``; off by
  default: slower than eager on the 2-core CPUs it was measured on, see ``bench/RESULTS.md``);
* :mod:`.connectors` -- RLlib's default EnvRunner connector pipelines run as one function each
  (``fast_path(sampler="lean")``, the default);
* :mod:`.env_runner` -- ``LeanSingleAgentEnvRunner``: RLlib's EnvRunner, the same episodes, its metrics
  buffered until ``get_metrics()`` (``fast_path(env_runner="lean")``, the default);
* :mod:`.module` -- the SAC RLModule with constant-time ``train()`` / ``eval()``;
* :mod:`.gemm` -- the learner's GEMMs by oneDNN where torch's MKL runs a generic path (``fast_path(gemm=...)``);
* :mod:`.catalog` -- the paper's SAC networks (critic on concat(obs, action)).
"""
