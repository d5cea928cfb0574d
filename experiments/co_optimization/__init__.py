"""`python -m experiments.co_optimization {pendulum,biped}`: the Unity report's
co-optimization study (section 6) with statistics over seeds.

    python -m experiments.co_optimization pendulum --out runs/coopt-pendulum          # GPU, 10 seeds
    python -m experiments.co_optimization biped --out runs/coopt-biped --seeds 5
    python -m experiments.co_optimization pendulum --tiny --out /tmp/coopt            # CPU smoke run

Protocol ("co-optimization" = the robot's mass is an input of the policy):
  (1) co_opt:       train on random masses in the training range WITH the mass input
                    (`observe_params=True`);
  (2) fixed:        train on a fixed low mass WITHOUT it;
  (3) evaluate (1) at the low mass and compare with (2) at the low mass;
  (4) evaluate (2) at the high mass and compare with (1) at the high mass;
  (5) random_blind: (extra) train on random masses WITHOUT the mass input, evaluate at
                    the high mass.
All seeds of one setting train together as ONE vmapped `runner.run` call (the settings
differ in env options, so each is its own program), in --out/<setting>/ (config.json,
metrics.csv, checkpoints/: `ppo_mjx.load_policy(out/co_opt, index=seed)` reloads one).

Evaluation is one vectorised program per setting (`ppo_mjx.evaluate.evaluate_at_params`):
every seed's policy x every pinned mass x `eval_envs` envs, deterministic (mean) action,
each env's first episode only, the same initial states for every policy and mass.

Masses. Pendulum: bob `mass`, training range 0.1-1.0 kg, fixed/low 0.1 kg, high 1.0 kg,
generalization curve 0.1-1.5 kg (15 points). Biped: `torso_mass` (torso + head), training
range 5-15 kg (around the 10 kg default; whole walker 23-33 kg), fixed/low 5 kg (the low
end, as the pendulum's 0.1 kg), high 15 kg, curve 5-20 kg (16 points: the same relative
extension beyond the range as the pendulum's 1.0 -> 1.5 kg). The observed mass is
normalised by the task's nominal range (pendulum 0.1-1.0, biped 5-20 kg).

Metrics. Pendulum: reset time (s: time to swing over the top, 20 s if it never does; lower
is better) and cumulative reward (episode return; higher is better). Biped: distance (m)
and return (higher is better), plus time upright. Per seed, a metric is the mean over the
evaluation envs; tables give mean +- 95% CI over seeds with the t-distribution
(mean +- t_{0.975, n-1} s / sqrt(n)), comparisons a Welch t-test.

Convergence. For each setting and seed, the env steps (and wall-clock, including compile)
until the training return, smoothed by a trailing moving average over 5% of the updates,
reaches 90% of its own final return (mean of the last 10% of updates) and stays there to the
end of training. The report found co-optimization converged ~20% faster (25 vs 34 minutes).

Writes to --out: table.md, generalization.png, training_curves.png, results.json.
--tiny (or PPO_MJX_TINY=1): 2 seeds, 16 envs, 4 updates, 4 masses, 4 evaluation envs.
GPU defaults (10 seeds): pendulum = preset pendulum_gpu (2048 envs, 20M env steps per seed;
~7.5M env steps/s per program on one H100, the study ~4 min), biped = preset biped_gpu cut
to 1024 envs and 4M env steps per seed (measured with 5 seeds: ~5 min on a shared H100).
"""

from experiments.co_optimization.analysis import compare, convergence, instability, smooth, training_claims
from experiments.co_optimization.command import main
from experiments.co_optimization.spec import GPU_SEEDS, ROWS, SETTINGS, SPECS, default_config, setting_options
from experiments.co_optimization.study import evaluate_settings, run_study, summarize, train_settings

__all__ = [
    "GPU_SEEDS",
    "ROWS",
    "SETTINGS",
    "SPECS",
    "compare",
    "convergence",
    "default_config",
    "evaluate_settings",
    "instability",
    "main",
    "run_study",
    "setting_options",
    "smooth",
    "summarize",
    "train_settings",
    "training_claims",
]
