"""The algorithm: the config and its switch table, the networks, the losses, the reward composed
once, the rollout step, the posterior Q(c|·), the learner (PPO), the adversarial updates and the
pretraining of Alg. 1 line 2. Imports only the layers below it (``seairl.envs``, ``seairl.experts``,
``seairl.data``; tests/test_layers.py)."""


def configure_torch(threads: int) -> None:
    """The process's torch settings for a session: ``threads`` intra-op threads (1 by default, so
    sessions run side by side without oversubscribing the cores) and denormal floats flushed to
    zero (``torch.set_flush_denormal``). Tiny gradients of the tanh networks otherwise become
    denormals, which the CPU handles far more slowly: measured here, the VAE pretraining on MT10
    (seed 0, one thread, idle) took 112 s with them and 78 s without, stopping at the same step."""
    import torch

    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
