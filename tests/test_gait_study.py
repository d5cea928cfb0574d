"""The gait study (issue 44) end to end at a tiny size: two reward tables of one biped in one
program, the claims recomputed from the per-seed data with scipy, and the campaign filing it
(claims file, results.md section, side-by-side frames and video rendered on this machine)."""

import json
import os
import shutil

import numpy as np
import pytest
from scipy import stats

import envs
from experiments import campaign, claims_registry, gait_study
from ppo_mjx import presets

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = [
    "--seeds",
    "2",
    "--num-envs",
    "4",
    "--total-steps",
    "128",
    "--set",
    "rollout_length=16",
    "--set",
    "num_minibatches=2",
    "--set",
    "num_epochs=1",
    "--eval-envs",
    "2",
]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("gait") / "study")
    gait_study.main(["--out", out, *TINY])
    return out


def test_the_two_arms_are_the_report_reward_and_the_gait_preset(study):
    """Point 0 trains on the biped's own reward table, point 1 on biped_gait's; nothing else differs."""
    points = json.load(open(os.path.join(study, "run", "config.json")))
    grid = points["grid"]
    report = {k.split(".", 1)[1]: v[0] for k, v in grid.items()}
    gait = {k.split(".", 1)[1]: v[1] for k, v in grid.items()}
    defaults = envs.get_class("biped").REWARD_WEIGHTS
    assert report == {t: defaults[t] for t in report} and report["forward_velocity"] == 1.0
    assert gait == presets.BIPED_GAIT_WEIGHTS
    assert set(report) == set(defaults)  # every term of the table is set on both arms


def test_claims_recomputed_from_the_per_seed_data_with_scipy(study):
    results = json.load(open(os.path.join(study, "results.json")))
    saved = json.load(open(os.path.join(study, "claims.json")))["claims"]
    per_seed = results["per_seed"]
    ps = []
    for (metric, better, fraction, claim), record in zip(gait_study.CLAIMS, saved):
        assert record["claim"] == claim and record["study"] == gait_study.STUDY
        a = np.array(per_seed["gait"][metric])
        b = fraction * np.array(per_seed["report"][metric])
        sign = 1 if better == "higher" else -1
        assert record["effect"] == pytest.approx(sign * float(np.mean(a - b)), rel=1e-9, abs=1e-12)
        p = stats.ttest_rel(a, b).pvalue
        assert record["p"] == pytest.approx(p, rel=1e-9) or (np.isnan(p) and np.isnan(record["p"]))
        ps.append(p)
    holm = sorted(ps)
    assert (
        max(r["p_holm"] for r in saved) == pytest.approx(min(1.0, max(holm[0] * 2, holm[1])), rel=1e-9)
        or np.isnan(ps).any()
    )
    registered = {e.claim for e in claims_registry.REGISTRY if e.study == gait_study.STUDY}
    assert registered == {c[3] for c in gait_study.CLAIMS}
    assert {e.family_name() for e in claims_registry.REGISTRY if e.study == gait_study.STUDY} == {"gait study"}
    for metric in gait_study.METRICS:
        assert len(per_seed["gait"][metric]) == 2 and np.isfinite(per_seed["report"][metric]).all()


def test_the_campaign_files_the_study_with_both_gaits_rendered(study, tmp_path):
    docs = tmp_path / "docs"
    shutil.copytree(os.path.join(ROOT, "docs"), docs, ignore=shutil.ignore_patterns("videos", "figures", "lab"))
    before = open(docs / "results.md").read()
    written = campaign.file_step("gait", "biped_gait_study", study, str(docs), "LINE", video_steps=3)
    assert json.load(open(docs / "data" / "gait_claims.json")) == json.load(open(os.path.join(study, "claims.json")))
    results = open(docs / "results.md").read()
    section = results[results.index(campaign.GAIT_BEGIN) : results.index(campaign.GAIT_END)]
    assert (
        "| flight |" in section and "the gait reward halves the time in flight" in section and "From: LINE" in section
    )
    assert "](figures/biped_gait_study.png)" in section  # links relative to results.md
    assert (
        results.replace(section, "").replace(campaign.GAIT_END, "").rstrip() == before.rstrip()
    )  # nothing else touched
    assert os.path.getsize(docs / "videos" / "biped_gait_study.mp4") > 0
    import matplotlib.image

    frames = matplotlib.image.imread(docs / "figures" / "biped_gait_study.png")
    assert frames.shape[0] > 100 and str(docs / "figures" / "biped_gait_study.png") in written
    campaign.file_step("gait", "biped_gait_study", study, str(docs), "LINE2", video_steps=0)  # filed again: replaced
    again = open(docs / "results.md").read()
    assert again.count(campaign.GAIT_BEGIN) == 1 and "From: LINE2" in again and "From: LINE\n" not in again


def test_bad_arguments_are_refused_before_anything_is_written(tmp_path):
    for argv, message in (
        (["--seeds", "1"], "--seeds"),
        (["--eval-envs", "0"], "--eval-envs"),
        (["--set", "nosuch=1"], "nosuch"),
    ):
        with pytest.raises((ValueError, SystemExit)) as e:
            gait_study.main(["--out", str(tmp_path / "never"), *argv])
        assert message in str(e.value)
        assert not (tmp_path / "never").exists()
    with pytest.raises(ValueError, match="holds no gait study"):
        gait_study.main(["analyse", "--out", str(tmp_path / "none")])
