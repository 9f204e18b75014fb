"""Learning tests with thresholds chosen from measured runs (docs/findings.md, "Learning tests").

They take one to a few minutes each on 2 cores and run in CI (marked slow only for selection)."""
import pytest

from seairl.core.config import preset
from seairl.data.demos import collect_demos, save_demos
from seairl.io.sessions import read_table
from seairl.training.trainer import Trainer


@pytest.mark.slow
def test_gail_from_random_init_learns_hopper(tmp_path):
    """The adversarial phase itself learns: a random start (``init="scratch"``, PPO at the
    from-scratch rates 3e-4 x 10 epochs) and no BC term (bc_weight 0).

    GAIL on Hopper oscillates (returns rise, collapse and recover between evaluations), so the
    test asks whether the run *reaches* a return far above the untrained policy's, not where the
    last evaluation happens to fall. Measured 2026-12-15 at this code (123k steps, evaluation every
    10 iterations, 3 episodes; expert 3,279): seed 0: 16 -> best 2,869 (last 275); seed 1: 220 ->
    2,331 (last); seed 2: 6 -> 823 (last). Asserted: best > max(4 x start, 600) — seed 2 passes
    it by 1.4x (the earlier threshold of 1,000 would fail seed 2); an untrained or broken learner
    stays near its start (6-220, and 200-400 over the first 20 iterations of every seed)."""
    demos = tmp_path / "hopper.npz"
    save_demos(collect_demos("hopper", 10, progress=False), demos)
    cfg = preset("gail", suite="hopper", seed=0, steps=60 * 2048, demos=str(demos), eval_every=10,
                 eval_episodes=3, init="scratch", hidden=(64, 64), bc_weight=0.0, sessions_dir=str(tmp_path), session="gail-hopper")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "gail-hopper", "evals").groupby("iteration")["mean_return"].mean()
    first, best = ev.loc[0], ev.drop(index=0).max()
    assert best > max(4 * first, 600), f"GAIL did not learn: {first:.0f} -> best {best:.0f} ({ev.to_dict()})"


@pytest.mark.slow
def test_seairl_beats_its_own_vae_initialisation_on_two_ml5_scenarios(tmp_path):
    """SEAIRL must end above the success rate of the VAE-initialised policy it started from,
    so the test cannot pass on behaviour cloning alone.

    The start is deliberately weak (2x64, 100 pretraining steps, the expert's a_{t-1}; the default
    pretraining already solves both scenarios, which would make "beats its start" vacuous — that
    case is test_finetuning_keeps_its_start...) and the BC term is off (the paper's objective).
    "End" is the mean of the evaluations in the last third of the run (iterations 20, 25, 30):
    success moves by ±0.1-0.2 between evaluations 5 iterations apart. Measured 2026-12-15 at this
    code (β = 0, 60k steps, 25 episodes per scenario every 5 iterations): seed 0: 0.00 -> 0.18
    (evaluations 0, 0, .14, .14, .18, .18, .18); seed 1: 0.00 -> 0.29 (.. .18, .30, .40); seed 2:
    0.02 -> 0.44 (.. .38, .44, .50). Asserted: end >= start + 0.1 and start < 0.9 (seed 0 passes
    by 0.08; the test runs seed 0). The decoder sees the state on every row (``vae_state_dropout`` 0, the default
    when this was measured): the weak start is the point here, not the posterior."""
    scen = ("door-unlock-v3", "button-press-topdown-v3")
    demos = tmp_path / "ml5.npz"
    save_demos(collect_demos("ml5", 10, scenarios=scen, progress=False), demos)
    cfg = preset("seairl", suite="ml5", scenarios=scen, seed=0, steps=60_000, demos=str(demos),
                 hidden=(64, 64), pretrain_max_steps=100, vae_prev_action="expert", vae_state_dropout=0.0, bc_weight=0.0,
                 eval_every=5, eval_episodes=25, sessions_dir=str(tmp_path), session="seairl-ml5")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "seairl-ml5", "evals").groupby("iteration")["success_rate"].mean()
    first = ev.loc[0]
    end = ev[ev.index >= ev.index.max() * 2 / 3].mean()
    assert first < 0.9, f"the VAE initialisation already solves it ({first:.2f}); the test would be vacuous"
    assert end >= first + 0.1, f"SEAIRL did not improve on its VAE initialisation: {first:.2f} -> {end:.2f} ({ev.to_dict()})"


KEEP_SCENARIOS = ("door-unlock-v3", "button-press-topdown-v3")


def run_keeps_its_start(tmp_path, seed: int = 0, steps: int = 20_000, pretrain_steps: int = 2500):
    """SEAIRL with the preset's defaults on two ML5 train scenarios (10 demonstrations each), the VAE pretraining
    run for ``pretrain_steps`` (the default's minimum before it may stop on held-out likelihood; the default's
    own fit took 80 of the test's 120 s); returns the success rate of every in-training evaluation
    (iteration -> rate; 25 episodes per scenario every 5 iterations; iteration 0 is the pretrained start)."""
    demos = tmp_path / "ml5.npz"
    save_demos(collect_demos("ml5", 10, scenarios=KEEP_SCENARIOS, progress=False), demos)
    cfg = preset("seairl", suite="ml5", scenarios=KEEP_SCENARIOS, seed=seed, steps=steps, demos=str(demos),
                 pretrain_max_steps=pretrain_steps, eval_every=5, eval_episodes=25, sessions_dir=str(tmp_path),
                 session="seairl-keeps")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "seairl-keeps", "evals").groupby("iteration")["success_rate"].mean()
    return {int(k): float(v) for k, v in ev.items()}


@pytest.mark.slow
def test_finetuning_keeps_its_start_on_two_ml5_scenarios(tmp_path):
    """With the default recipe (pretraining as strong as BC, here run for 2,500 steps; PPO at the fine-tuning rates
    with the annealed BC term) SEAIRL's adversarial phase never falls below the policy it starts from.

    Asserted: the start is strong (>= 0.8) and no later evaluation is below start − 0.1 (50
    episodes per evaluation: the sampling std near 0.9 is 0.04). Measured (seeds 0-2):
    today's recipe, 40k steps: 0.98 at every evaluation; 1.00 at every one; 1.00 at every one;
    20k steps: the same, 0.98 / 1.00 / 1.00 at every evaluation; 20k steps with the pretraining run for 2,500
    steps (what the test runs, 2026-12-24: 48-65 s a run, against 118 s with the full pretraining in that day's
    idle suite run): 0.98, 0.98, 0.98; 0.98, 1.00, 1.00; 0.98, 0.98, 0.98. The recipe before issue 12 (commit
    502a09d's defaults, the same harness with its full pretraining, 40k steps) fails it: seed 0 started at 0.72
    and fell to 0.56 and 0.46 (iterations 5 and 10) before ending at 0.92; seed 1: 1.00 → 1.00, 0.96, 0.98,
    0.98; seed 2: 0.98 → 0.98, 1.00, 1.00, 1.00 — so the old recipe fails at seed 0, the seed this test runs (a weak start,
    then a fall of 0.26 by iteration 10, inside these 20k steps), and passes at seeds 1 and 2. Whether the old
    recipe also fails with the pretraining capped at 2,500 steps is not measured (its weak start came from its
    pretraining)."""
    ev = run_keeps_its_start(tmp_path, seed=0)
    start, later = ev[0], {k: v for k, v in ev.items() if k > 0}
    assert start >= 0.8, f"pretraining gave a weak start ({start:.2f}; {ev})"
    assert later and min(later.values()) >= start - 0.1, f"fine-tuning fell below its start ({ev})"


@pytest.mark.slow
def test_sac_gail_learns_hopper_where_ppo_cannot_at_the_same_steps(tmp_path):
    """The off-policy learner's point (issue 14): SAC-GAIL from a random start (``init="scratch"``,
    bc_weight 0, 2x64 networks, SAC's defaults otherwise: UTD 1, batch 256, 2,000 warm-up steps) reaches
    within 20k environment steps a return PPO-GAIL reaches at no seed in 20k or 40k.

    Measured 2026-12-17 at this code (10 demonstrations, evaluation every 19 iterations of 256 steps, 3
    episodes; the expert's return is ~3,280), best evaluation after the start:
    SAC, 20k steps: seed 0: 17 -> 984; seed 1: 220 -> 313; seed 2: 6 -> 1,019 (~1,000: upright for the
    whole 1,000-step episode, not yet hopping; 75-90 s each, three processes on 2 cores).
    PPO (its scratch rates, same networks and demonstrations), 20k steps: 244, 313, 232; 40k steps: 397,
    338, 232 (6-11 s each). Asserted for seed 0: best > 600 — above every PPO seed's best at 20k and at 40k
    by 1.5x or more; seed 1 of SAC would not pass it (SAC, like PPO, differs much across seeds here)."""
    demos = tmp_path / "hopper.npz"
    save_demos(collect_demos("hopper", 10, progress=False), demos)
    cfg = preset("gail", suite="hopper", learner="sac", seed=0, steps=20_000, demos=str(demos), eval_every=19,
                 eval_episodes=3, checkpoint_every=39, init="scratch", hidden=(64, 64), bc_weight=0.0,
                 sessions_dir=str(tmp_path), session="gail-sac-hopper")
    Trainer(cfg, progress=False).train()
    ev = read_table(tmp_path / "gail-sac-hopper", "evals").groupby("env_step")["mean_return"].mean()
    first, best = ev.iloc[0], ev.iloc[1:].max()
    assert best > 600, f"SAC-GAIL did not learn within 20k steps: {first:.0f} -> best {best:.0f} ({ev.to_dict()})"
