"""Learning algorithms, each a pure ``train(config, env, heuristic, heuristic_params, key, progress=None)``.

Every learner trains in the run skeleton (``heurl.algos.skeleton``), which owns the evaluation
schedule, the evaluation and test episodes, the best checkpoint, progress and the stored policies; a
learner brings its update step, ``act(policy, obs, key, deterministic)`` and, where it has one,
``value(policy, obs)`` (``heurl.algos.registry.Algorithm``)."""


def register(algo) -> None:
    """Make ``algorithms[].name: algo.name`` train with ``algo``, a ``heurl.algos.registry.Algorithm``."""
    from heurl.algos.registry import register as register_algorithm

    register_algorithm(algo)
