"""experiments.numbers: the README's numbers table from docs' data (hand-computed cases here;
the committed README against the committed data is tests/test_claims_registry.py's)."""

import os
import shutil

import pytest

from experiments import numbers

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
H100 = {"device": "NVIDIA H100 80GB HBM3", "date": "2026-12-30"}


def test_the_fair_race_row_is_brax_over_ours_on_the_warm_cache():
    race = {
        "env": "franka_reach",
        "measured": H100,
        "warm": {
            "ours": {"time_to_threshold_s": 10.0, "time_to_threshold_after_startup_s": 4.0},
            "brax": {"time_to_threshold_without_evals_s": 30.0, "time_to_threshold_after_startup_s": 8.0},
        },
    }
    claim, value, _ = numbers.fair_race_row({"info": {}, "race": [race]}, "")
    assert "(H100, 2026-12-30; goal 1×)" in claim
    assert value == "reach 3× (startup excluded: 2×)"  # 30 / 10 and 8 / 4
    race["warm"]["ours"]["time_to_threshold_after_startup_s"] = None  # ours never got there after startup
    assert (
        numbers.fair_race_row({"info": {}, "race": [race]}, "")[1]
        == "reach 3× (startup excluded: – (a side never reached it))"
    )
    _, value, _ = numbers.fair_race_row({"info": {}, "race": [{"env": "biped"}]}, "")  # raced before the pair
    assert value.startswith("not measured")


def test_acceptance_pages_are_read_as_the_acceptance_wrote_them():
    docs = os.path.join(ROOT, "docs")
    words, where = numbers._page_words(os.path.join(docs, "acceptance", "biped_h100.md"))
    assert (words, where) == ("met at 1.81 min", "H100, 2026-12-12")
    words, where = numbers._page_words(os.path.join(docs, "acceptance", "lift_h100_speed_limit_shared.md"))
    assert where == "H100, 2026-12-13" and words.startswith("**not met**: success 0 at 8.")
    assert numbers._gpu("1 x cpu (cpu)") == "CPU" and numbers._gpu("NVIDIA H200") == "H200"


def test_check_names_the_row_that_differs(tmp_path, capsys):
    readme = tmp_path / "README.md"
    shutil.copy(os.path.join(ROOT, "README.md"), readme)
    numbers.main(["--readme", str(readme), "--check"])  # the committed README is the generator's
    readme.write_text(readme.read_text().replace("12× faster", "15× faster"))
    with pytest.raises(SystemExit) as stop:
        numbers.main(["--readme", str(readme), "--check"])
    assert stop.value.code == 1 and "15× faster" in capsys.readouterr().out
    numbers.main(["--readme", str(readme)])
    assert readme.read_text() == open(os.path.join(ROOT, "README.md")).read()  # rewritten from the data
    readme.write_text("# no block\n")
    with pytest.raises(SystemExit, match="no <!-- numbers -->"):
        numbers.main(["--readme", str(readme)])
