"""Two learning tests with thresholds chosen from measured runs (README, "Learning tests").

They take a few minutes each on 2 cores and run in CI (marked slow only for selection)."""
import pytest

from seairl.config import preset
from seairl.data.demos import collect_demos, save_demos
from seairl.sessions import read_table
from seairl.trainer import Trainer


@pytest.mark.slow
def test_gail_from_random_init_learns_hopper(tmp_path):
    """The adversarial phase itself learns: no BC/VAE initialisation.

    Measured (seed 0, expert 3,279): untrained policy 16 -> 2,613 at 123k steps (60 iterations);
    on the way 785 at 31k steps and a dip to 170-280 at 61k-92k, so the test runs to 123k."""
    demos = tmp_path / "hopper.npz"
    save_demos(collect_demos("hopper", 10, progress=False), demos)
    cfg = preset("gail", suite="hopper", seed=0, steps=60 * 2048, demos=str(demos), eval_every=0,
                 eval_episodes=3, bc_iters=0, sessions_dir=str(tmp_path), session="gail-hopper")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "gail-hopper", "evals")
    first = ev[ev.iteration == 0]["mean_return"].mean()
    last = ev[ev.iteration == ev.iteration.max()]["mean_return"].mean()
    assert first < 100, f"the untrained policy should fall at once (return {first:.0f})"
    assert last > max(10 * first, 1000), f"GAIL did not learn: {first:.0f} -> {last:.0f}"


@pytest.mark.slow
def test_seairl_beats_its_own_vae_initialisation_on_two_ml5_scenarios(tmp_path):
    """SEAIRL must end above the success rate of the VAE-initialised policy it started from,
    so the test cannot pass on behaviour cloning alone.

    Measured (seed 0, 60k steps, 100 VAE iterations): 0.25 -> 0.60 success (20 episodes)."""
    scen = ("door-unlock-v3", "button-press-topdown-v3")
    demos = tmp_path / "ml5.npz"
    save_demos(collect_demos("ml5", 10, scenarios=scen, progress=False), demos)
    cfg = preset("seairl", suite="ml5", scenarios=scen, seed=0, steps=60_000, demos=str(demos),
                 vae_iters=100, eval_every=0, eval_episodes=10, sessions_dir=str(tmp_path), session="seairl-ml5")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "seairl-ml5", "evals")
    first = ev[ev.iteration == 0]["success_rate"].mean()
    last = ev[ev.iteration == ev.iteration.max()]["success_rate"].mean()
    assert first < 0.9, f"the VAE initialisation already solves it ({first:.2f}); the test would be vacuous"
    assert last >= first + 0.1, f"SEAIRL did not improve on its VAE initialisation: {first:.2f} -> {last:.2f}"
