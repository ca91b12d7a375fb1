"""Learning algorithms, each a pure ``train(config, env, heuristic, heuristic_params, key)``."""
