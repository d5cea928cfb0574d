"""Every verdict published under docs/data/ follows from its committed per-seed data: each
claim's test is rerun from its inputs and the family decided again (Holm) must give the same
effect, CI, p, adjusted p and verdict as the file, which results.md's generated block shows."""
import glob
import json
import os

import pytest

from experiments import claims, report2

DOCS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")
FILES = sorted(glob.glob(os.path.join(DOCS, "data", "*_claims.json")))


def test_published_claim_data_exists():
    assert FILES, "docs/data/ holds no *_claims.json: every published verdict needs its data"


@pytest.mark.parametrize("path", FILES, ids=[os.path.basename(p) for p in FILES])
def test_every_published_verdict_is_recomputed_from_its_data(path):
    saved = json.load(open(path))["claims"]
    as_json = lambda c: json.dumps(c, sort_keys=True)
    assert as_json(claims.recompute(saved)) == as_json(saved)
    results = open(os.path.join(DOCS, "results.md")).read()
    for c in saved:  # the generated table shows each verdict as decided from the data
        assert f"| {c['study']} | {report2.cell(c['claim'])} | **{c['verdict']}** |" in results
