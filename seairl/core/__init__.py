"""The algorithm: the config and its switch table, the networks, the losses, the reward composed
once, the rollout step, the posterior Q(c|·), the learner (PPO), the adversarial updates and the
pretraining of Alg. 1 line 2. Imports only the layers below it (``seairl.envs``, ``seairl.experts``,
``seairl.data``; tests/test_layers.py)."""
