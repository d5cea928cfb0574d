"""An independent check of every published claim: each verdict in docs/data/*_claims.json is
recomputed here with scipy and numpy directly (not through experiments.claims), every number of
results.md's claim tables and of the README's numbers table is checked against the data or
docs/benchmarks.json, and the registry and the data must cover each other. The mutations at
the end (swapped arms, a reversed direction, an edited p, a smaller family, a deleted data
file, an edited README count) are each shown to make the check fail."""

import copy
import glob
import json
import math
import os
import re
import shutil

import numpy as np
import pytest
from scipy import stats

from experiments import campaign, claims_registry
from experiments.claims_registry import REGISTRY, data_claims, status

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")


# ------------------------------------------------------------------ the independent recomputation


def p_value(kind: str, inputs: dict) -> tuple[float, float, int]:
    """(effect in the claimed direction, two-sided p, n) of one test, from scipy directly."""
    if kind == "arms":
        a, b = np.asarray(inputs["a"], float), np.asarray(inputs["b"], float)
        sign = 1 if inputs.get("better", "higher") == "higher" else -1
        if a.size == b.size and inputs.get("paired", True) is not False:
            ok = np.isfinite(a) & np.isfinite(b)
            res = stats.ttest_rel(a[ok], b[ok])
            return sign * float(np.mean(a[ok] - b[ok])), float(res.pvalue), int(ok.sum())
        res = stats.ttest_ind(a[np.isfinite(a)], b[np.isfinite(b)], equal_var=False)
        return sign * float(np.nanmean(a) - np.nanmean(b)), float(res.pvalue), int(min(a.size, b.size))
    if kind == "trend":  # OLS of y on the grid rank with one dummy per seed (a different route than claims.trend)
        y = np.asarray(inputs["y"], float)
        y = y[:, np.isfinite(y).all(0)]
        P, S = y.shape
        rank = stats.rankdata(np.asarray(inputs["x"], float)) - 1
        design = np.column_stack([np.repeat(rank, S)] + [np.tile(np.eye(S)[s], P) for s in range(S)])
        coef, rss, _, _ = np.linalg.lstsq(design, y.ravel(), rcond=None)
        df = P * S - S - 1
        se = math.sqrt(float(rss[0]) / df * np.linalg.inv(design.T @ design)[0, 0])
        sign = 1 if inputs["direction"] == "higher" else -1
        return sign * float(coef[0]), float(2 * stats.t.sf(abs(coef[0] / se), df)), S
    if kind == "logrank":  # scipy's log-rank test; Peto's log hazard ratio from its z and a vectorised variance
        ta, tb = np.asarray(inputs["times_a"], float), np.asarray(inputs["times_b"], float)
        ea, eb = np.asarray(inputs["reached_a"]) > 0, np.asarray(inputs["reached_b"]) > 0
        res = stats.logrank(
            stats.CensoredData(uncensored=ta[ea], right=ta[~ea]), stats.CensoredData(uncensored=tb[eb], right=tb[~eb])
        )
        t, e = np.concatenate([ta, tb]), np.concatenate([ea, eb])
        u = np.unique(t[e])[:, None]
        n = (t[None] >= u).sum(1)
        n_a = (ta[None] >= u).sum(1)
        d = (e[None] & (t[None] == u)).sum(1)
        v = float(np.sum(np.where(n > 1, d * n_a * (n - n_a) * (n - d) / (n**2 * np.maximum(n - 1, 1)), 0.0)))
        # scipy's statistic is (O_a - E_a) / sqrt(V): > 0 when a reaches the threshold sooner than expected
        sign = 1 if inputs.get("better", "lower") == "lower" else -1
        return sign * float(res.statistic) / math.sqrt(v), float(res.pvalue), int(min(ta.size, tb.size))
    raise NotImplementedError(f"no independent check for test kind {kind!r}: write one before publishing it")


def holm(ps: list[float]) -> list[float]:
    """Holm's step-down adjusted p values, from the definition."""
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out, running = [0.0] * len(ps), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        out[i] = running
    return out


def problems_of_file(records: list[dict], family_size: int | None = None) -> list[str]:
    """Where a data file's published effect, p, adjusted p or verdict differs from the
    independent recomputation (Holm over the file's family: every claim in it, and, where the
    file names its registered `family_size`, the family's claims not run, at p = 1)."""
    found = []
    recomputed = [p_value(c["kind"], c["inputs"]) for c in records]
    padding = [1.0] * max(0, (family_size or 0) - len(records))
    adjusted = holm([p for _, p, _ in recomputed] + padding)[: len(records)]
    for c, (effect, p, n), p_holm in zip(records, recomputed, adjusted):
        verdict = "inconclusive" if not p_holm < 0.05 else ("agrees" if effect > 0 else "disagrees")
        for name, mine, theirs in (("effect", effect, c["effect"]), ("p", p, c["p"]), ("Holm p", p_holm, c["p_holm"])):
            if not math.isclose(mine, theirs, rel_tol=1e-6, abs_tol=1e-12):
                found.append(f"{c['claim']}: {name} {theirs} published, {mine} recomputed")
        if n != c["n"] or verdict != c["verdict"]:
            found.append(f"{c['claim']}: n {c['n']} / {c['verdict']} published, n {n} / {verdict} recomputed")
    return found


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e[+-]?\d+)?", text)]


def problems_of_results(records: list[dict], results: str) -> list[str]:
    """Where results.md's claim-table row of a claim is missing or prints another verdict, effect,
    CI, n, p or adjusted p than the data (to the 3 significant figures it prints)."""
    found = []
    for c in records:
        cell = c["claim"].replace("|", "\\|")
        rows = [l for l in results.splitlines() if l.startswith(f"| {c['study']} | {cell} |")]
        if len(rows) != 1:
            found.append(f"{c['claim']}: {len(rows)} rows in results.md")
            continue
        cells = [x.strip() for x in rows[0].strip("|").split(" | ")]
        if cells[2] != f"**{c['verdict']}**":
            found.append(f"{c['claim']}: results.md says {cells[2]}, the data {c['verdict']}")
        printed = _numbers(cells[3])[:3] + [float(cells[4]), float(cells[5]), float(cells[6])]
        for mine, theirs in zip(printed, [c["effect"], *c["ci"], c["n"], c["p"], c["p_holm"]]):
            if not math.isclose(mine, theirs, rel_tol=6e-3, abs_tol=1e-12):
                found.append(f"{c['claim']}: results.md prints {mine}, the data {theirs}")
    return found


FILES = sorted(glob.glob(os.path.join(DOCS, "data", "*_claims.json")))


@pytest.mark.parametrize("path", FILES, ids=[os.path.basename(p) for p in FILES])
def test_every_published_verdict_is_recomputed_independently(path):
    saved = json.load(open(path))
    assert problems_of_file(saved["claims"], saved.get("family_size")) == []
    if "family_size" in saved:  # the registry's size of the family, not what has run
        keys = {(c["study"], c["claim"]) for c in saved["claims"]}
        family = {e.family_name() for e in REGISTRY if e.key in keys}
        assert len(family) == 1 and saved["family_size"] == claims_registry.family_size(family.pop())


@pytest.mark.parametrize("path", FILES, ids=[os.path.basename(p) for p in FILES])
def test_results_md_prints_the_data(path):
    assert problems_of_results(json.load(open(path))["claims"], open(os.path.join(DOCS, "results.md")).read()) == []


# ------------------------------------------------------------------ registry and data cover each other


def problems_of_coverage(docs: str) -> list[str]:
    data = data_claims(docs)
    keys = {e.key for e in REGISTRY}
    plan = {s.name for s in campaign.load_plan("default")}
    found = [f"{k}: in {v['file']}, registered nowhere" for k, v in data.items() if k not in keys]
    for e in REGISTRY:
        s = status(e, data)
        if s == "not run" and e.plan_step not in plan:
            found.append(f"{e.key}: not run, and no step of the GPU plan runs it ({e.plan_step!r})")
        if s == "current" and (data[e.key]["kind"] != e.test):
            found.append(f"{e.key}: registered as {e.test}, tested as {data[e.key]['kind']}")
    files = {v["file"] for v in data.values()}
    for path in glob.glob(os.path.join(docs, "data", "*_claims.json")):
        if os.path.relpath(path, docs) not in files:
            found.append(f"{path}: belongs to no claim")
    return found


def test_registry_and_data_cover_each_other():
    assert problems_of_coverage(DOCS) == []
    counts = {s: sum(status(e, data_claims(DOCS)) == s for e in REGISTRY) for s in ("current", "stale", "not run")}
    assert counts["current"] == sum(len(json.load(open(p))["claims"]) for p in FILES) and counts["stale"] > 0


def test_registered_directions_match_the_data():
    """Each current claim is tested in the direction the registry (the report) states."""
    data = data_claims(DOCS)
    for e in REGISTRY:
        if e.key in data:
            inputs = data[e.key]["inputs"]
            assert inputs.get("better", inputs.get("direction")) == e.direction, e.key


# ------------------------------------------------------------------ the README's numbers table


def readme_problems(readme: str, bench: dict, report2: list[dict]) -> list[str]:
    found = []
    race = {}
    for r in bench["race"]:  # the goal row: the lower of wall-clock and Brax without its evaluation passes
        ours = r["ours"]["time_to_threshold_s"]
        brax = [r["brax"]["time_to_threshold_s"], r["brax"].get("time_to_threshold_without_evals_s")]
        ratio = min(b / ours for b in brax if b is not None)
        if r["env"] != "franka_lift" or r["num_envs"] == 1024:  # lift's goal row is its 1,024-env race
            race[r["env"]] = ratio
    row = next(l for l in readme.splitlines() if l.startswith("| Brax / ours, time to a return"))
    printed = dict(re.findall(r"(pendulum|biped|reach|lift) (\d+\.\d+)×", row))
    for env, key in (("pendulum", "pendulum"), ("biped", "biped"), ("franka_reach", "reach"), ("franka_lift", "lift")):
        if key not in printed or abs(float(printed[key]) - race[env]) > 0.006:
            found.append(f"README race {key}: {printed.get(key)} printed, {race[env]:.3f} in benchmarks.json")
    found += fused_problems(readme, bench)
    speed = {}  # ours / Brax env steps/s: per env the lowest of the speed table and the races, divided here
    for r in bench.get("brax", []) + bench["race"]:
        if "invalid" not in r:
            ours, brax = (
                (r["ours"]["steps_per_s"], r["brax"]["steps_per_s"])
                if "ours" in r
                else (r["ours_steps_per_s"], r["brax_steps_per_s"])
            )
            speed[r["env"]] = min(ours / brax, speed.get(r["env"], ours / brax))
    row = next(l for l in readme.splitlines() if l.startswith("| ours / Brax's PPO, env steps/s"))
    printed = dict(re.findall(r"(pendulum|biped|reach|lift) (\d+\.\d+)×", row))
    for env, key in (("pendulum", "pendulum"), ("biped", "biped"), ("franka_reach", "reach"), ("franka_lift", "lift")):
        if key not in printed or abs(float(printed[key]) - speed[env]) > 0.006:
            found.append(f"README speed {key}: {printed.get(key)} printed, {speed[env]:.3f} in benchmarks.json")
    row = next(l for l in readme.splitlines() if l.startswith("| vmapped 8 × 4 sweep"))
    sweep = bench["sweep"]["sequential_s"] / bench["sweep"]["grid_s"]
    if f"{sweep:.2g}× faster" not in row:
        found.append(f"README sweep: {row.split(' | ')[1]!r} printed, {sweep:.3g}× in benchmarks.json")
    report1 = json.load(open(os.path.join(DOCS, "data", "report1_claims.json")))["claims"]
    for report, records in (("report 1", report1), ("report 2", report2)):
        verdicts = [c["verdict"] for c in records]
        row = next(l for l in readme.splitlines() if l.startswith(f"| {report}'s claims with data"))
        want = (
            f"({len(verdicts)} of the ",
            f"{verdicts.count('agrees')} agree",
            f"{verdicts.count('disagrees')} refuted",
            f"{verdicts.count('inconclusive')} inconclusive",
        )
        found += [f"README {report} row lacks {w!r}" for w in want if w not in row]
    return found


def fused_problems(readme: str, bench: dict) -> list[str]:
    """The fused/raw row against env steps/s in benchmarks.json, divided here: fused over raw of
    the same env at 4,096 envs, and the resets section's pool columns."""
    row = next(l for l in readme.splitlines() if l.startswith("| fused training against the env's raw physics"))
    fused_part, _, pool_part = row.split(" | ")[1].partition("side by side:")
    found = []
    for env, key in (("franka_reach", "reach"), ("franka_lift", "lift")):
        at = [r for section in ("raw", "fused") for r in bench[section] if r["env"] == env and r["num_envs"] == 4096]
        raw, fused = (next(r["steps_per_s"] for r in at if (r.get("preset") is not None) == f) for f in (False, True))
        resets = next(r for r in bench["resets"] if r["env"] == env and r["num_envs"] == 4096)
        pool = resets["fused_steps_per_s"]["pool"] / resets["raw_steps_per_s"]["pool"]
        for part, want, what in ((fused_part, fused / raw, "fused/raw"), (pool_part, pool, "fused/raw, pool")):
            printed = re.search(rf"{key} (\d+\.\d+)", part)
            if not printed or abs(float(printed.group(1)) - want) > 0.0006:
                found.append(f"README {what} {key}: {printed and printed.group(1)} printed, {want:.4f} in the data")
    return found


def test_readme_numbers_come_from_the_data():
    readme = open(os.path.join(ROOT, "README.md")).read()
    bench = json.load(open(os.path.join(DOCS, "benchmarks.json")))
    report2 = json.load(open(os.path.join(DOCS, "data", "report2_claims.json")))["claims"]
    assert readme_problems(readme, bench, report2) == []
    from experiments import numbers

    block = readme[readme.index(numbers.BEGIN) : readme.index(numbers.END) + len(numbers.END)]
    assert block == numbers.table(DOCS)  # `python -m experiments.numbers` wrote every row; none is typed
    for path in glob.glob(os.path.join(DOCS, "data", "campaign", "*", "acceptance.json")):  # each filed run's
        r = json.load(open(path))  # final value, as the acceptance wrote it, is in its task's row
        row = next(l for l in readme.splitlines() if l.startswith(f"| {r['task']} ≥"))
        assert f"{r['final'][r['metric']]:.3g} at {r['final']['wall_s'] / 60:.1f} min" in row, (path, row)


# ------------------------------------------------------------------ the check fails where it should


def test_mutations_are_caught(tmp_path):
    records = json.load(open(os.path.join(DOCS, "data", "report2_claims.json")))["claims"]
    results = open(os.path.join(DOCS, "results.md")).read()
    swapped = copy.deepcopy(records)
    swapped[0]["inputs"]["a"], swapped[0]["inputs"]["b"] = swapped[0]["inputs"]["b"], swapped[0]["inputs"]["a"]
    assert problems_of_file(swapped)  # swapped arms: the effect's sign, and with it the verdict
    reversed_ = copy.deepcopy(records)
    reversed_[4]["inputs"]["better"] = {"higher": "lower", "lower": "higher"}[reversed_[4]["inputs"]["better"]]
    assert problems_of_file(reversed_)  # a reversed direction turns "agrees" into "disagrees"
    assert problems_of_file(records[:5])  # a smaller family: other Holm p values
    edited = copy.deepcopy(records)
    edited[2]["p"] = edited[2]["p"] / 10
    assert problems_of_file(edited)
    row = next(l for l in results.splitlines() if l.startswith(f"| {records[4]['study']} | "))
    cells = row.split(" | ")
    cells[5] = "0.0123"  # an edited p in results.md
    assert problems_of_results(records, results.replace(row, " | ".join(cells)))
    assert problems_of_results(records, results.replace("**agrees**", "**disagrees**", 1))  # a reversed prose verdict
    docs = tmp_path / "docs"
    os.makedirs(docs / "data")
    for path in FILES:  # a deleted data file: its registered claims lose their data, and no plan step runs them
        if os.path.basename(path) != "report2_claims.json":
            shutil.copy(path, docs / "data")
    assert any("not run, and no step of the GPU plan runs it" in p for p in problems_of_coverage(str(docs)))
    (docs / "data" / "orphan_claims.json").write_text(json.dumps({"claims": [{**records[0], "study": "nobody"}]}))
    assert any("registered nowhere" in p for p in problems_of_coverage(str(docs)))
    readme = open(os.path.join(ROOT, "README.md")).read()
    bench = json.load(open(os.path.join(DOCS, "benchmarks.json")))
    assert readme_problems(readme.replace("3 agree", "4 agree"), bench, records)
    assert readme_problems(readme.replace("1 agree, 1 refuted", "2 agree, 0 refuted"), bench, records)  # report 1
    assert readme_problems(readme.replace("biped 1.55×", "biped 2.4×"), bench, records)
    assert readme_problems(readme.replace("lift 0.869", "lift 0.9"), bench, records)  # an edited fused/raw
    assert readme_problems(readme.replace("reach 1.08×", "reach 1.8×"), bench, records)  # an edited speed
    assert readme_problems(readme.replace("12× faster", "15× faster"), bench, records)
    assert readme_problems(readme.replace("lift 0.842", "lift 0.872"), bench, records)  # the pool's, swapped
