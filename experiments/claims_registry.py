"""Every claim of both reports, registered with its test before any data of a current run is read.

One `Registered` entry per claim: the report's sentence, the quantity, the arms (or factor),
the direction, the test (its sidedness justified in one line), the distribution each arm is
evaluated on, and the Holm family it is decided in. The families are fixed here, one per
report (and one per sweep study), never by what has run. A post-hoc comparison (the best point
against the runner-up, chosen after seeing the data) is `posthoc`: reported, outside any family.

A claim's status is read from docs/data (`status`):
  current   its per-seed data and verdict are in docs/data/*_claims.json (test_claims_registry
            recomputes them independently, with scipy);
  stale     an old run's numbers are printed with no verdict (report 1's sections);
  not run   no data yet; `plan_step` names the GPU plan's step that runs it.

Registered after the fact, and said so: the sweep's γ claims (2026-12-21 data) and report 2's
pendulum claims were tested before this registry existed; their entries restate the tests that
were run then, unchanged, so that the registry cannot be fitted to their outcome.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import os

TWO_SIDED = "two-sided: a result in the other direction is reported as a refutation, so both tails are tested"


@dataclasses.dataclass(frozen=True)
class Registered:
    report: str  # "report 1", "report 2", "sweep" or "gait study" (issue 44: report 2's suggested reward)
    study: str  # the study name the data files use
    claim: str  # the sentence as the data files and results.md print it
    quantity: str
    arms: str  # the arms compared, or the factor and its levels
    direction: str  # which way the report says it goes
    test: str  # claims.py kind: arms (paired t / Welch), trend (slope, seeds as blocks), best, spread
    sidedness: str = TWO_SIDED
    evaluation: str = ""  # what each arm is evaluated on
    family: str = ""  # Holm family; default: the report
    posthoc: bool = False  # chosen after seeing the data: reported, outside every family
    stale: bool = False  # an old run's numbers are printed, without a verdict
    plan_step: str = ""  # the GPU plan's step that produces its data, for a claim not run

    @property
    def key(self) -> tuple[str, str]:
        return self.study, self.claim

    def family_name(self) -> str:
        return self.family or self.report


_COOPT = (
    "(1) random masses with the mass observed, (2) fixed low mass, (5) random masses without the mass "
    "input; every arm evaluated on the same masses, deterministic policy, eval envs per seed"
)
_BLUE = "co-optimization pendulum (pendulum_blue)"


def _coopt(study: str, env_label: str, plan_step: str = "") -> list[Registered]:
    """Report 2's co-optimization claims for one study (its three experiments, on two metrics each,
    and the three training-curve claims)."""
    metrics = (
        (("reset time (s)", "lower"), ("cumulative reward", "higher"))
        if "pendulum" in study
        else (("distance (m)", "higher"),)
    )
    out = []
    for name, claim, arms in (
        (
            "A",
            "the fixed-mass policy (2) is best on the mass it was trained on: (2) beats (1) at the low mass",
            "(2) vs (1)",
        ),
        ("B", "co-optimization generalises: (1) beats (2) at the high mass", "(1) vs (2)"),
        ("extra", "it is the mass input, not randomisation: (1) beats (5) at the high mass", "(1) vs (5)"),
    ):
        for label, better in metrics:
            out.append(
                Registered(
                    "report 2",
                    study,
                    f"{name}: {claim} ({label})",
                    label,
                    arms,
                    better,
                    "arms",
                    evaluation=_COOPT + f" ({env_label})",
                    plan_step=plan_step,
                )
            )
    training = (
        (
            "co-optimization (1) converges faster than (2) (the report: ~20%, 25 vs 34 min)",
            "env steps to 90% of the final return",
            "lower",
        ),
        (
            "co-optimization's learning is less stable before convergence",
            "mean |return change| per update before convergence / |final return|",
            "higher",
        ),
        ("co-optimization converges to a slightly higher reward", "final training return", "higher"),
    )
    for claim, quantity, better in training:
        out.append(
            Registered(
                "report 2",
                study,
                claim,
                quantity,
                "(1) vs (2)",
                better,
                "arms",
                evaluation="training episodes: (1)'s over random masses, (2)'s at the fixed mass "
                "(as the report's figure; not a like-for-like comparison)",
                plan_step=plan_step,
            )
        )
    return out


def _report1(task: str) -> list[Registered]:
    plan = f"report1_{task}"
    study = lambda s: f"report 1: {task} {s}"
    rows = [
        ("gamma", "higher γ helped", "final return", "γ grid 0.8–0.995", "higher", "trend"),
        ("gae_lambda", "higher λ helped", "final return", "λ grid", "higher", "trend"),
        ("learning_rate", "higher η helped", "final return", "η grid", "higher", "trend"),
        (
            "learning_rate",
            "higher η converges faster",
            "env steps to the threshold (never: the whole run)",
            "η grid",
            "higher",
            "trend",
        ),
        (
            "clip_ratio",
            "low ε helped (lowest against highest ε)",
            "final return",
            "lowest ε vs highest ε",
            "higher",  # the lowest ε's final return above the highest's (the direction of the quantity)
            "arms",
        ),
        (
            "scheduler_preprocessor",
            "the KL-adaptive η-scheduler helped",
            "final return",
            "lr_schedule kl_adaptive vs constant, averaged over normalize_obs",
            "higher",
            "arms",
        ),
        (
            "scheduler_preprocessor",
            "the standardising preprocessor helped",
            "final return",
            "normalize_obs true vs false, averaged over lr_schedule",
            "higher",
            "arms",
        ),
    ]
    return [
        Registered(
            "report 1",
            study(s),
            claim,
            q,
            arms,
            d,
            test,
            evaluation="training episodes, per seed",
            stale=task == "lift",  # lift's studies ran before the 2026-12-18 fixes; reach's reran on the GPU plan
            plan_step=plan,
        )
        for s, claim, q, arms, d, test in rows
    ]


REGISTRY: list[Registered] = [
    *_report1("reach"),
    *_report1("lift"),
    Registered(
        "report 2",
        "unity pendulum",
        "blue clearly does better than orange",
        "final return",
        "blue (lr 3e-5, β 0.01, ε 0.1) vs orange (3e-4, 0.005, 0.2), 10 seeds each, at 0.5 kg",
        "higher",
        "arms",
        evaluation="training episodes at 0.5 kg, per seed",
    ),
    Registered(
        "report 2",
        "unity pendulum",
        "orange prefers exploring to exploiting (its policy entropy is higher)",
        "policy entropy (nats, mean over training)",
        "orange vs blue",
        "higher",
        "arms",
        evaluation="training updates at 0.5 kg, per seed",
    ),
    *_coopt(_BLUE, "pendulum, masses 0.1–1.0 kg"),
    *_coopt("co-optimization biped (biped_gpu)", "biped, torso masses 5–15 kg", plan_step="report2_biped"),
    Registered(
        "report 2",
        "unity biped",
        "red performs the best",
        "distance (m)",
        "red vs every other setting",
        "higher",
        "best",
        sidedness="one-sided per alternative (intersection-union: red must beat each); "
        "refuted if any beats it (Bonferroni)",
        evaluation="training episodes, per seed",
        plan_step="unity_biped",
    ),
    Registered(
        "report 2",
        "unity biped",
        "tuning loses its effect with fall detection",
        "spread (sample sd) of the settings' distance",
        "with vs without fall detection",
        "lower",
        "spread",
        evaluation="training episodes, per seed",
        plan_step="unity_biped",
    ),
    Registered(
        "report 2",
        "fall detection biped",
        "fall detection makes training faster",
        "wall-clock to the threshold (a seed that never reached it: censored at its run's end)",
        "with vs without detection",
        "lower",
        "logrank",
        sidedness=TWO_SIDED + "; a log-rank test, which takes a seed that never reached the threshold as censored",
        evaluation="both settings evaluated with fall detection, distance before falling",
        plan_step="report2_biped",
    ),
    *[
        Registered(
            "gait study",
            "gait study biped",
            claim,
            quantity,
            arms,
            direction,
            "arms",
            evaluation="every (arm, seed) policy deterministic on the same 64 first episodes, fall detection on",
            family="gait study",
            plan_step="biped_gait_study",
        )
        for claim, quantity, arms, direction in (
            (
                "the gait reward halves the time in flight",
                "fraction of time with no foot on the floor",
                "gait (biped_gait) vs 0.5 x report, paired by seed",
                "lower",
            ),
            (
                "the gait reward keeps >= 70% of the report reward's distance",
                "distance (m)",
                "gait (biped_gait) vs 0.7 x report, paired by seed",
                "higher",
            ),
        )
    ],
    Registered(
        "sweep",
        "sweep: gamma on pendulum",
        "the final return rises with γ",
        "final return",
        "γ grid",
        "higher",
        "trend",
        evaluation="training episodes at 0.5 kg, 3 seeds",
        family="sweep gamma",
    ),
    Registered(
        "sweep",
        "sweep: gamma on pendulum",
        "higher γ reaches the threshold in fewer env steps",
        "env steps to the return threshold",
        "γ grid",
        "higher",
        "trend",
        evaluation="training episodes at 0.5 kg, 3 seeds",
        family="sweep gamma",
    ),
    Registered(
        "sweep",
        "sweep: gamma on pendulum",
        "gamma=0.95 beats the runner-up gamma=0.99",
        "final return",
        "best vs runner-up, both picked from the data",
        "higher",
        "arms",
        posthoc=True,
        evaluation="training episodes at 0.5 kg, 3 seeds",
        family="sweep gamma",
    ),
]


def family_size(family: str) -> int:
    """The number of registered claims decided in `family` (post-hoc comparisons are outside)."""
    return sum(e.family_name() == family and not e.posthoc for e in REGISTRY)


def data_claims(docs: str) -> dict[tuple[str, str], dict]:
    """Every claim record in docs/data/*_claims.json, by (study, claim)."""
    out = {}
    for path in sorted(glob.glob(os.path.join(docs, "data", "*_claims.json"))):
        for c in json.load(open(path))["claims"]:
            out[(c["study"], c["claim"])] = {**c, "file": os.path.relpath(path, docs)}
    return out


def status(entry: Registered, data: dict) -> str:
    """current (data in docs/data), stale (old numbers, no verdict) or not run."""
    if entry.key in data:
        return "current"
    return "stale" if entry.stale else "not run"
