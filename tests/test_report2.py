"""experiments.report2: report 2's claims from several studies, decided as one Holm family,
with a data file from which every verdict is recomputed."""

import json
import os
import shutil

import numpy as np
import pytest

from experiments import claims, report2

MADE = {"date": "2026-12-21T00:00:00+00:00", "commit": "abc123", "command": "python -m x", "device": "1 x cpu (cpu)"}


def _study_dirs(tmp_path):
    """A unity-style claims.json with two claims and a fall-detection results.json with one,
    from known per-seed data (made by the same `claims.tested` the studies call)."""
    rng = np.random.default_rng(0)
    blue, orange = 10 + rng.normal(0, 1, 6), 8 + rng.normal(0, 1, 6)
    unity = [
        {**claims.tested("arms", a=blue, b=orange, better="higher"), "claim": "blue beats orange"},
        {
            **claims.tested("arms", a=orange + 0.01 * rng.normal(size=6), b=orange, better="higher"),
            "claim": "orange explores more",
        },
    ]
    fall = [
        {
            **claims.tested("arms", a=[1e6, 1.2e6, 0.9e6], b=[4e6, 4e6, 4e6], better="lower"),
            "claim": "fall detection is faster",
        }
    ]
    u, f = tmp_path / "unity-pendulum", tmp_path / "fall"
    u.mkdir(), f.mkdir()
    # as the studies write them: decided within the study first
    json.dump({"study": "pendulum", "claims": claims.decide(unity), "provenance": MADE}, open(u / "claims.json", "w"))
    json.dump({"claims": claims.decide(fall), "speedup": {}, "provenance": MADE}, open(f / "results.json", "w"))
    return [str(u), str(f)], unity + fall


def test_claims_of_several_studies_are_decided_as_one_family(tmp_path):
    dirs, records = _study_dirs(tmp_path)
    results = tmp_path / "docs" / "results.md"
    results.parent.mkdir()
    results.write_text("# Results\n\nhand-written prose\n")
    decided = report2.write(dirs, str(results))
    assert [c["study"] for c in decided] == ["unity pendulum", "unity pendulum", "fall detection biped"]
    assert [c["p_holm"] for c in decided] == pytest.approx(claims.holm([r["p"] for r in records]))  # m = 3, not 2
    assert decided[0]["verdict"] == "agrees" and decided[2]["verdict"] == "agrees"
    data = json.load(open(tmp_path / "docs" / report2.DATA))
    assert data["sources"]["unity pendulum"]["provenance"] == MADE
    as_json = lambda c: json.dumps(c, sort_keys=True)
    assert as_json(claims.recompute(data["claims"])) == as_json(data["claims"])
    text = results.read_text()
    assert text.startswith("# Results\n\nhand-written prose\n") and text.count(report2.BEGIN) == 1
    assert "2026-12-21, commit abc123, `python -m x`, 1 x cpu (cpu)" in text
    assert all(f"**{c['verdict']}**" in text for c in decided)
    shutil.rmtree(dirs[1])  # a study reported before keeps its claims in the data file
    before = results.read_text()
    with pytest.raises(ValueError, match=r"already holds the claims of \['unity pendulum'\].*--update-docs"):
        report2.write(dirs[:1], str(results))  # committed claims are replaced only when asked
    assert results.read_text() == before
    again = report2.write(dirs[:1], str(results), update=True)
    assert as_json(again) == as_json(decided)  # the same family, decided again: the same verdicts
    text = results.read_text()
    assert text.count(report2.BEGIN) == 1 and "| fall detection biped |" in text and "hand-written prose" in text


def test_two_co_optimization_studies_of_one_env_are_two_studies():
    """The study's name carries the --preset its command named: the blue-preset study and the
    default one do not collide, and neither replaces the other's claims."""
    made = lambda command: {**MADE, "command": command}
    assert (
        report2.preset_suffix(made("python -m experiments.co_optimization pendulum --preset pendulum_blue"))
        == " (pendulum_blue)"
    )
    assert (
        report2.preset_suffix(made("python -m experiments.co_optimization pendulum --preset=pendulum_gpu"))
        == " (pendulum_gpu)"
    )
    assert report2.preset_suffix(made("python -m experiments.co_optimization pendulum")) == ""
    assert report2.preset_suffix(None) == ""


def test_a_claim_without_its_inputs_is_refused_before_anything_is_written(tmp_path):
    dirs, _ = _study_dirs(tmp_path)
    saved = json.load(open(os.path.join(dirs[1], "results.json")))
    del saved["claims"][0]["inputs"]
    json.dump(saved, open(os.path.join(dirs[1], "results.json"), "w"))
    results = tmp_path / "results.md"
    with pytest.raises(ValueError, match="without their test inputs"):
        report2.write(dirs, str(results))
    assert not results.exists() and not (tmp_path / report2.DATA).exists()
    with pytest.raises(ValueError, match="holds no study results"):
        report2.write([str(tmp_path)], str(results))


def test_an_undefined_test_written_as_null_is_recomputed_from_its_inputs(tmp_path):
    """The studies' JSON (experiments.common.jsonable) writes NaN as null; the family is decided from
    the inputs, so such a claim is inconclusive with "–" in the table, not an error."""
    from experiments.common import jsonable

    u = tmp_path / "unity-pendulum"
    u.mkdir()
    tie = {**claims.tested("arms", a=[1.0, 1.0], b=[1.0, 1.0], better="higher"), "claim": "a tie"}  # no spread: p NaN
    json.dump(
        jsonable({"study": "pendulum", "claims": claims.decide([tie]), "provenance": MADE}),
        open(u / "claims.json", "w"),
    )
    assert json.load(open(u / "claims.json"))["claims"][0]["p"] is None
    results = tmp_path / "results.md"
    decided = report2.write([str(u)], str(results))
    assert decided[0]["verdict"] == "inconclusive" and np.isnan(decided[0]["p"])
    assert "| unity pendulum | a tie | **inconclusive** | 0 (– to –) | 2 | – | – |" in results.read_text()
