"""The algorithm: the config and its switch table, the networks, the losses, the reward composed
once, the rollout step, the posterior Q(c|·), the learner (PPO), the adversarial updates and the
pretraining of Alg. 1 line 2. Imports nothing above it but ``seairl.envs``/``seairl.data`` and,
for :meth:`~seairl.core.reward.LearnedReward.from_session` and ``load_models``, :mod:`seairl.io.sessions`."""
