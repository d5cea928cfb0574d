"""The GPU campaign on CPU: the tiny plan (PPO_MJX_TINY=1) goes run -> stop midway -> resume ->
pack -> ingest into a copy of docs/; a step too long for the budget is skipped; a bundle of
other code is refused; the bundle keeps to the device tool's limits; filed docs name the
bundle's device and commit."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from experiments import campaign
from ppo_mjx import provenance

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")


def _campaign(*args, env=None, check=True):
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.campaign", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=dict(os.environ, **(env or {})),
        timeout=600,
    )
    if check and proc.returncode:
        raise AssertionError(f"campaign {args} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def _wait(predicate, timeout_s: float, what: str):
    t = time.time()
    while not predicate():
        if time.time() - t > timeout_s:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def cut_and_resumed(tmp_path_factory):
    """A tiny campaign killed (the whole process session, as a lost machine would) while its
    acceptance step trains, then resumed to the end."""
    out = str(tmp_path_factory.mktemp("campaign") / "run")
    docs = str(tmp_path_factory.mktemp("docs") / "docs")
    shutil.copytree(DOCS, docs)
    tiny = {"PPO_MJX_TINY": "1"}
    started = _campaign("run", "--out", out, "--budget-minutes", "30", "--detach", "--docs", docs, env=tiny)
    assert "started process" in started.stdout
    pid = int(open(os.path.join(out, "campaign.pid")).read())
    ckpts = os.path.join(out, "tiny_acceptance", "checkpoints")
    _wait(
        lambda: os.path.isdir(ckpts) and any(s.isdigit() for s in os.listdir(ckpts)),
        400,
        "the acceptance's first checkpoint",
    )
    os.killpg(pid, signal.SIGKILL)  # the campaign and the step it runs, at once
    _wait(lambda: campaign._proc_state(pid) == "zombie" or not os.path.exists(f"/proc/{pid}"), 30, "the kill")
    killed = json.load(open(os.path.join(out, "campaign.json")))
    status = _campaign("status", out).stdout
    resumed = _campaign("run", "--out", out, "--budget-minutes", "30", "--resume", "--docs", docs, env=tiny)
    return out, docs, killed, status, resumed


def test_run_stop_resume(cut_and_resumed):
    out, _, killed, status, resumed = cut_and_resumed
    steps = {s["name"]: s for s in killed["steps"]}
    assert killed["plan"] == "tiny"  # PPO_MJX_TINY=1 turns the default plan into the tiny one
    assert steps["tiny_sweep"]["status"] == "done" and steps["tiny_acceptance"]["status"] == "running"
    assert "tiny_acceptance" in status and "running" in status  # status names the step in flight
    record = json.load(open(os.path.join(out, "campaign.json")))
    steps = {s["name"]: s for s in record["steps"]}
    assert {n: s["status"] for n, s in steps.items()} == {
        "tiny_sweep": "done",
        "tiny_points": "done",
        "tiny_acceptance": "done",
        "too_long": "skipped",
        "tiny_bench": "done",
    }
    # the cut step went on through its own --resume, from its checkpoint
    first, second = steps["tiny_acceptance"]["attempts"]
    assert not first["resumed"] and second["resumed"] and second["command"].endswith("--resume")
    assert "--set gamma=" in second["command"]  # the grid's best point, from best.json
    log = open(os.path.join(out, "tiny_acceptance", "log.txt")).read()
    assert "resum" in log.lower()
    report = json.load(open(os.path.join(out, "tiny_acceptance", "acceptance.json")))
    assert report["final"]["update"] == 1200 and len(report["checkpoints"]) == 12  # trained to the end: 153,600 / 128
    # the step that could not fit says so; every attempt records the GPU check and provenance
    assert steps["too_long"]["reason"].startswith("needs 999 min,") and "min left" in steps["too_long"]["reason"]
    assert steps["too_long"]["attempts"] == []
    for a in first, second:
        assert a["gpu"]["exclusive"] is None and a["device"] == "cpu" and a["commit"] == record["commit"]
    assert "ended" not in first  # the kill left it unfinished
    assert second["wall_s"] > 0 and second["started"] <= second["ended"] and second["rc"] == 0
    assert len(record["parts"]) == 2 and all("ended" in p for p in record["parts"][1:])
    assert "campaign tiny" in resumed.stdout


def test_pack_within_limits(cut_and_resumed):
    out = cut_and_resumed[0]
    files = campaign.pack(out)
    sizes = [os.path.getsize(os.path.join(out, "bundle", f)) for f in files]
    assert "campaign.json" in files and len(files) <= 8 and max(sizes) <= 16 * 2**20 and sum(sizes) <= 64 * 2**20
    stage = os.path.join(out, "unpacked")
    campaign.unpack(os.path.join(out, "bundle"), stage)
    ck = os.path.join(stage, "tiny_acceptance", "checkpoints")
    (step,) = os.listdir(ck)  # the latest checkpoint only, and only its policy: no full training state
    assert sorted(os.listdir(os.path.join(ck, step))) == [
        "_CHECKPOINT_METADATA",
        "commit_success.txt",
        "meta",
        "policy",
    ]
    assert not any(d in ("tb", "state") for _, dirs, _ in os.walk(stage) for d in dirs)


def test_pack_leaves_out_what_does_not_fit(tmp_path):
    """Small limits stand in for the tool's: the largest results and then policies stay out,
    are listed in the manifest, and every part keeps to the per-file size."""
    out = tmp_path / "c"
    (out / "a" / "checkpoints" / "7" / "policy").mkdir(parents=True)
    (out / "a" / "checkpoints" / "7" / "state").mkdir()
    (out / "campaign.json").write_text(json.dumps({"steps": []}))
    rng = __import__("numpy").random.default_rng(0)
    for name, size in (("a/small.csv", 1000), ("a/mid.json", 300_000), ("a/big.csv", 3_000_000)):
        (out / name).write_bytes(rng.bytes(size))  # incompressible
    (out / "a/checkpoints/7/policy/p").write_bytes(rng.bytes(400_000))
    (out / "a/checkpoints/7/state/s").write_bytes(rng.bytes(100))
    limits = campaign.Limits(files=4, file_bytes=200_000, total_bytes=2**20 + 800_000)
    files = campaign.pack(str(out), limits)
    sizes = [os.path.getsize(out / "bundle" / f) for f in files]
    assert len(files) <= 4 and max(sizes) <= 200_000 and sum(sizes) <= limits.total_bytes
    stage = tmp_path / "u"
    campaign.unpack(str(out / "bundle"), str(stage))
    manifest = json.load(open(stage / "manifest.json"))
    assert sorted(manifest["left_out"]) == ["a/big.csv", "a/checkpoints/7/policy/p"]
    assert (stage / "a" / "mid.json").read_bytes() == (out / "a" / "mid.json").read_bytes()
    assert not (stage / "a" / "checkpoints" / "7" / "state").exists()


def test_ingest_names_device_and_commit(cut_and_resumed):
    out, docs, *_ = cut_and_resumed
    record = json.load(open(os.path.join(out, "campaign.json")))
    done = campaign.ingest(os.path.join(out, "bundle"), docs, video_steps=40, stage=os.path.join(out, "staged"))
    assert sorted(done) == ["tiny_acceptance", "tiny_bench", "tiny_points", "tiny_sweep"]  # too_long was skipped
    results = open(os.path.join(docs, "results.md")).read()
    block = results[results.index(campaign.BEGIN) : results.index(campaign.END)]
    sha = record["commit"][:12]
    for name in done:
        row = next(line for line in block.splitlines() if line.startswith(f"| [{name}]"))
        assert f"commit {sha}" in row and ", cpu;" in row and "not checked (nvidia-smi unavailable" in row
    assert "**met**" in next(line for line in block.splitlines() if "tiny_acceptance" in line)
    page = open(os.path.join(docs, "campaign", "tiny_acceptance.md")).read()
    assert f"commit {sha}" in page and "| update |" in page
    assert os.path.getsize(os.path.join(docs, "videos", "tiny_acceptance.mp4")) > 1000
    assert os.path.exists(os.path.join(docs, "figures", "campaign_tiny_acceptance.png"))
    assert os.path.exists(os.path.join(docs, "data", "campaign", "tiny_sweep", "summary.json"))
    assert "| gamma |" in open(os.path.join(docs, "campaign", "tiny_points.md")).read()
    assert os.path.exists(os.path.join(docs, "benchmarks_quick.json"))

    # the rest of results.md is untouched
    def outside_block(text):  # results.md without its campaign block (the committed docs may have one)
        if campaign.BEGIN not in text:
            return text.rstrip("\n")
        return (text[: text.index(campaign.BEGIN)] + text[text.index(campaign.END) + len(campaign.END) :]).rstrip("\n")

    assert outside_block(results) == outside_block(open(os.path.join(DOCS, "results.md")).read())
    # a campaign run against these docs skips what was filed from the same code
    again = os.path.join(out, "again")
    _campaign("run", "--out", again, "--budget-minutes", "30", "--docs", docs, env={"PPO_MJX_TINY": "1"})
    statuses = {s["name"]: s["status"] for s in json.load(open(os.path.join(again, "campaign.json")))["steps"]}
    assert statuses == {
        "tiny_sweep": "current",
        "tiny_points": "current",
        "tiny_acceptance": "current",
        "too_long": "skipped",
        "tiny_bench": "current",
    }
    # a best_of step whose sweep is current (filed) takes the best point from the filed best.json
    steps_path = os.path.join(docs, campaign.STEPS_DATA)
    filed = json.load(open(steps_path))
    del filed["steps"]["tiny_acceptance"]
    json.dump(filed, open(steps_path, "w"))
    third = os.path.join(out, "third")
    _campaign("run", "--out", third, "--budget-minutes", "30", "--docs", docs, env={"PPO_MJX_TINY": "1"})
    rerun = {s["name"]: s for s in json.load(open(os.path.join(third, "campaign.json")))["steps"]}
    assert rerun["tiny_sweep"]["status"] == "current" and rerun["tiny_acceptance"]["status"] == "done"
    best = json.load(open(os.path.join(docs, "data", "campaign", "tiny_sweep", "best.json")))["values"]
    assert all(f"{k}={v}" in rerun["tiny_acceptance"]["attempts"][-1]["command"] for k, v in best.items())


def test_ingest_refuses_other_code(cut_and_resumed, tmp_path):
    out = cut_and_resumed[0]
    bundle = tmp_path / "bundle"
    shutil.copytree(os.path.join(out, "bundle"), bundle)
    record = json.load(open(bundle / "campaign.json"))
    record["code"]["ppo_mjx/gae.py"] = "0" * 64
    del record["code"]["envs/pendulum.py"]
    (bundle / "campaign.json").write_text(json.dumps(record))
    docs = tmp_path / "docs"
    shutil.copytree(DOCS, docs)
    before = open(docs / "results.md").read()
    files_before = sorted(str(p.relative_to(docs)) for p in docs.rglob("*"))
    with pytest.raises(ValueError, match=r"ppo_mjx/gae.py \(changed\).*envs/pendulum.py \(only here\)"):
        campaign.ingest(str(bundle), str(docs), stage=str(tmp_path / "s1"))
    assert open(docs / "results.md").read() == before  # nothing written
    assert sorted(str(p.relative_to(docs)) for p in docs.rglob("*")) == files_before
    refused = _campaign("ingest", str(bundle), "--docs", str(docs), check=False)
    assert refused.returncode != 0 and "--allow-commit" in refused.stderr
    campaign.ingest(str(bundle), str(docs), allow_commit=True, video_steps=0, stage=str(tmp_path / "s2"))
    assert "made by other code" in open(docs / "results.md").read()
    filed = json.load(open(docs / "data" / "campaign" / "steps.json"))["steps"]
    ours = [filed[s["name"]] for s in record["steps"] if s["name"] in filed]
    assert ours and all(e["code_id"] is None for e in ours)  # never current for any code


def test_ingest_files_the_measured_sections_of_a_failed_bench(cut_and_resumed, tmp_path):
    """A bench step that failed after some sections had merged their rows (as the compile
    section's probes did on the GPU on 2026-12-22) is filed as partial, naming the sections and
    the error, and stays not current; a failed step of another kind is not filed."""
    import io
    import tarfile

    out = cut_and_resumed[0]
    record = json.load(open(os.path.join(out, "campaign.json")))
    by_name = {s["name"]: s for s in record["steps"]}
    bench, sweep = dict(by_name["tiny_bench"], status="failed"), dict(by_name["tiny_sweep"], status="failed")
    record["steps"] = [bench, sweep]
    rows = {"info": {"device": "cpu"}, "raw": [{"env": "pendulum", "num_envs": 16, "steps_per_s": 1.0}]}
    log = (
        '[bench] raw {"env": "pendulum"}\n[bench] compile ...\nTraceback (most recent call last):\n'
        '  File "x.py", line 1\nRuntimeError: compile probe failed: Traceback\n'
        "ModuleNotFoundError: No module named 'mujoco'\n"
    )
    files = {
        "tiny_bench/log.txt": log,
        "tiny_bench/benchmarks_quick.json": json.dumps(rows),
        "tiny_sweep/log.txt": "ValueError: never filed\n",
    }
    blob = io.BytesIO()
    with tarfile.open(fileobj=blob, mode="w:gz") as tar:
        for name, text in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(text.encode())
            tar.addfile(info, io.BytesIO(text.encode()))
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    (bundle / "bundle.tar.gz.00").write_bytes(blob.getvalue())
    (bundle / "campaign.json").write_text(json.dumps(record))
    docs = tmp_path / "docs"
    shutil.copytree(DOCS, docs)

    done = campaign.ingest(str(bundle), str(docs), video_steps=0, stage=str(tmp_path / "stage"))
    assert sorted(done) == ["tiny_bench"]
    entry = done["tiny_bench"]
    assert entry["status"] == "partial"
    assert "sections raw measured" in entry["headline"] and "No module named 'mujoco'" in entry["headline"]
    assert json.load(open(docs / "benchmarks_quick.json")) == rows
    assert "| partial |" in open(docs / "results.md").read()
    plan = [s for s in campaign.load_plan("tiny") if s.name == "tiny_bench"]
    assert campaign.current_steps(str(docs), record["code"], plan) == {}  # the next campaign runs it again


def test_ingest_files_a_cut_step_only_when_it_had_written_its_result(cut_and_resumed, tmp_path):
    """A step cut at its cap just after its closing line (lift's acceptance on 2026-12-22 printed
    "[acceptance] wrote" 2 s before its 23-min cap) is filed as done, the cut named in its line;
    a cut step whose log lacks the line is not filed."""
    out = str(tmp_path / "run")
    shutil.copytree(cut_and_resumed[0], out, ignore=shutil.ignore_patterns("bundle", "unpacked"))
    record = json.load(open(os.path.join(out, "campaign.json")))
    record["steps"] = [dict(s, status="cut") for s in record["steps"] if s["name"] in ("tiny_acceptance", "tiny_sweep")]
    json.dump(record, open(os.path.join(out, "campaign.json"), "w"))
    log_path = os.path.join(out, "tiny_acceptance", "log.txt")
    assert "[acceptance] wrote " in open(log_path).read()
    filed = []
    for case in ("finished", "unfinished"):
        if case == "unfinished":
            kept = [l for l in open(log_path) if not l.startswith("[acceptance] wrote ")]
            open(log_path, "w").writelines(kept)
        campaign.pack(out)
        docs = tmp_path / f"docs_{case}"
        shutil.copytree(DOCS, docs)
        filed.append(
            campaign.ingest(os.path.join(out, "bundle"), str(docs), video_steps=0, stage=str(tmp_path / f"s_{case}"))
        )
    finished, unfinished = filed
    assert sorted(finished) == ["tiny_acceptance"] and unfinished == {}  # a cut sweep has no closing line
    entry = finished["tiny_acceptance"]
    assert entry["status"] == "done" and "cut at its cap after its results were written" in entry["line"]
    assert entry["headline"].startswith(("**met**", "**not met**"))


def test_plan_errors_name_the_field(tmp_path):
    plan = tmp_path / "p.toml"
    cases = [
        ('name = "a"\nkind = "train"\ncommand = "x {out}"\nminutes = 1', r"kind 'train'; allowed: acceptance"),
        (
            'name = "a"\nkind = "sweep"\ncommand = "x {out}"\nminutes = 0',
            r"minutes 0; allowed: a number of minutes > 0",
        ),
        (
            'name = "a"\nkind = "sweep"\ncommand = "x {out}"\nminutes = 1\nafter = "b"',
            r"after 'b' is not an earlier step",
        ),
        ('name = "a"\nkind = "sweep"\ncommand = "x"\nminutes = 1\nbudget = 3', r"unknown field\(s\) \['budget'\]"),
        ('name = "a b"\nkind = "sweep"\ncommand = "x"\nminutes = 1', r"name 'a b'; allowed: letters"),
    ]
    for body, message in cases:
        plan.write_text("[[step]]\n" + body + "\n")
        with pytest.raises(ValueError, match=message):
            campaign.load_plan(str(plan))
    with pytest.raises(ValueError, match=r"no such plan; allowed: default, tiny"):
        campaign.load_plan("nosuch")
    refused = _campaign("run", "--plan", "nosuch", "--out", str(tmp_path / "never"), check=False)
    assert refused.returncode != 0 and "allowed: default, tiny" in refused.stderr
    assert not (tmp_path / "never").exists()  # refused before anything is written


def test_default_plan_order():
    """The committed plan's steps in order of value: the campaign issue's order, but with the
    lift grid at success 0 everywhere (2026-12-22) and reach's band acceptance first, then the
    25-minute lift acceptance at the grid's best point, then a second lever grid with its mean-
    action evaluations (that acceptance's policy steered by saturation and brought the cube to
    the target in 93% of its episodes but ended there in 19%), then the short steps a smaller
    window can still run."""
    plan = campaign.load_plan("default")
    names = [s.name for s in plan]
    assert names[:12] == [
        "lift_grid",
        "lift_grid_isaac_reset",
        "reach_acceptance_s0",
        "reach_band",
        "reach_band_acceptance_s0",
        "lift_acceptance_s0",
        "lift_levers2",
        "lift_levers2_eval",
        "lift_levers2_isaac_reset",
        "bench_compile",
        "report1_lift",
        "report1_reach",
    ]
    assert names.index("report2_biped") < names.index("unity_biped") < names.index("reach_acceptance_s1")
    assert all(s.minutes <= 25 for s in plan)  # each fits one GPU window
    assert names[-1] == "bench_franka_throughput"  # a 4-minute window's step, after all the rest


def test_code_fingerprint_tracks_task_and_learner_code(tmp_path):
    fp = provenance.code_fingerprint()
    assert "ppo_mjx/train.py" in fp and "envs/franka.py" in fp and "envs/assets/franka_lift.xml" in fp
    assert "ppo_mjx/cli.py" not in fp and not any(p.startswith("experiments/") for p in fp)
    assert campaign.code_differences(fp, dict(fp)) == []
    assert "ppo_mjx/presets.py::franka_lift::lift_gpu" in fp and "ppo_mjx/presets.py::biped::biped_gpu" in fp


def test_fingerprint_text_of_a_syntax_tree_is_the_same_on_python_3_11_to_3_13():
    """The GPU machine runs Python 3.12 and this one 3.11, whose ast.dump differ (3.12's
    `type_params`); a bundle from there must fingerprint like the same tree here. The text
    below was printed by 3.11.7, 3.12.1 and 3.13.0 alike."""
    import ast

    tree = ast.parse('class A:\n    def f(self, x: int = 1):\n        return f"{x}"')
    assert provenance._dump(tree) == (
        "Module(body=[ClassDef(name='A', body=[FunctionDef(name='f', args=arguments(args=[arg(arg='self'), "
        "arg(arg='x', annotation=Name(id='int', ctx=Load()))], defaults=[Constant(value=1)]), "
        "body=[Return(value=JoinedStr(values=[FormattedValue(value=Name(id='x', ctx=Load()), conversion=-1)]))])])])"
    )


def _tree_copy(tmp_path):
    root = tmp_path / "tree"
    for d in provenance.CODE_DIRS:
        shutil.copytree(os.path.join(provenance.ROOT, d), root / d, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def test_fingerprint_ignores_form_and_scopes_by_env(tmp_path):
    """Comments, docstrings and layout change no key; a change of code changes its file's key,
    and only the scopes (a step's `uses`) that depend on it."""
    root = _tree_copy(tmp_path)
    base = provenance.code_fingerprint(str(root))
    assert base == provenance.code_fingerprint()  # the copy is the tree
    exact = provenance.code_fingerprint(str(root), by_bytes=True)  # the stored programs' key: any edit
    gae = root / "ppo_mjx" / "gae.py"
    text = gae.read_text()
    body = text.split('"""', 2)[2]  # the module without its docstring
    gae.write_text('"""Another docstring."""\n# a comment\n\n' + body.replace("\n", "\n\n", 3))
    assert provenance.code_fingerprint(str(root)) == base
    edited = provenance.code_fingerprint(str(root), by_bytes=True)
    assert [k for k in exact if edited[k] != exact[k]] == ["ppo_mjx/gae.py"] and edited.keys() == exact.keys()
    gae.write_text(text + "\nX = 1\n")
    changed = provenance.code_fingerprint(str(root))
    assert campaign.code_differences(base, changed) == ["ppo_mjx/gae.py (changed)"]
    gae.write_text(text)

    def scopes_equal(fp):
        return {
            envs: provenance.scoped(fp, envs) == provenance.scoped(base, envs)
            for envs in (("biped",), ("franka_lift",), ("franka_reach",), ("pendulum",))
        }

    _edit(root / "envs" / "biped.py", "import", "import math\nimport")  # biped's task code
    _edit(root / "ppo_mjx" / "presets.py", "\n}\n", '\n    "biped_new": Preset("biped", {"gamma": 0.9}),\n}\n')
    assert scopes_equal(provenance.code_fingerprint(str(root))) == {
        ("biped",): False,
        ("franka_lift",): True,
        ("franka_reach",): True,
        ("pendulum",): True,
    }
    _edit(root / "ppo_mjx" / "presets.py", "\nPRESETS", "\nSKRL_LIFT = dict(SKRL_LIFT, gamma=0.9)\nPRESETS")
    assert scopes_equal(provenance.code_fingerprint(str(root))) == {
        ("biped",): False,
        ("franka_lift",): False,
        ("franka_reach",): True,
        ("pendulum",): True,
    }
    _edit(
        root / "envs" / "assets" / "franka_panda.xml",
        "<",
        "<!-- x --><",
    )
    assert scopes_equal(provenance.code_fingerprint(str(root)))[("franka_reach",)] is False
    _edit(root / "ppo_mjx" / "losses.py", "import", "import math\nimport")  # the learner: every scope
    assert not any(scopes_equal(provenance.code_fingerprint(str(root))).values())
    assert provenance.scoped(base, ()) == base
    with pytest.raises(ValueError, match=r"envs \['nosuch'\]: allowed: biped, franka_lift"):
        provenance.scoped(base, ("nosuch",))


def test_a_filed_step_stays_current_while_the_code_it_uses_is_unchanged(tmp_path):
    docs = tmp_path / "docs"
    base = provenance.code_fingerprint()
    steps = [
        campaign.Step("lift", "sweep", "x", 1.0, uses=("franka_lift",)),
        campaign.Step("all", "bench", "x", 1.0),
        campaign.Step("old", "sweep", "x", 1.0, uses=("franka_lift",)),
    ]
    filed = {
        "lift": {"status": "done", "code": base, "code_id": "x", "date": "d"},
        "all": {"status": "done", "code": base, "code_id": "x", "date": "d"},
        "old": {"status": "done", "code_id": campaign.code_id(base), "date": "d"},
    }  # filed without `code`
    (docs / "data" / "campaign").mkdir(parents=True)
    (docs / campaign.STEPS_DATA).write_text(json.dumps({"steps": filed}))
    assert sorted(campaign.current_steps(str(docs), base, steps)) == ["all", "lift", "old"]
    biped_edit = dict(base, **{"envs/biped.py": "0" * 64})
    assert sorted(campaign.current_steps(str(docs), biped_edit, steps)) == ["lift"]
    assert campaign.current_steps(str(docs), dict(base, **{"envs/franka.py": "0" * 64}), steps) == {}
    plan = tmp_path / "p.toml"
    plan.write_text('[[step]]\nname = "a"\nkind = "sweep"\ncommand = "x"\nminutes = 1\nuses = ["lift"]\n')
    with pytest.raises(ValueError, match=r"uses \['lift'\]; allowed: a list of env names"):
        campaign.load_plan(str(plan))


def test_every_default_step_names_the_envs_it_uses():
    """A step without `uses` would be rerun after work on any task: every step names its envs."""
    for step in campaign.load_plan("default"):
        assert step.uses, step.name
        for token, env in (("lift", "franka_lift"), ("reach", "franka_reach"), ("biped", "biped")):
            if token in step.name:
                assert env in step.uses or not step.uses, step.name


def _plan_invocations(command: str) -> list[tuple[str, list[str]]]:
    """(module, argv) of every `python -m MODULE ARGS` in a step's command (a `bash -c '...; ...'`
    one included)."""
    import shlex

    words = shlex.split(command)
    parts = [shlex.split(p) for p in words[2].split(";")] if words[:2] == ["bash", "-c"] else [words]
    return [(p[2], p[3:]) for p in parts if p[:2] == ["python", "-m"]]


def test_every_default_step_command_parses(tmp_path, monkeypatch):
    """Each command of the committed GPU plan is accepted by its module's own argument parser
    (with what the campaign appends: a best_of step's --set flags, a resumable step's --resume),
    so that no GPU window is lost to a misspelt flag. The parse stops the command before it runs."""
    import importlib

    from ppo_mjx import cli

    class Parsed(Exception):
        pass

    real = cli.parse_args

    def parse_only(parser, argv=None):
        real(parser, argv)
        raise Parsed

    monkeypatch.setattr(cli, "parse_args", parse_only)
    mains = {
        "experiments.bench": ("experiments.bench.__main__", "main"),
        "ppo_mjx.evaluate": ("ppo_mjx.cli", "evaluate_main"),
    }
    checked = 0
    for step in campaign.load_plan("default"):
        command = step.command.format(out=str(tmp_path / step.name), dir=str(tmp_path))
        for i, (module, argv) in enumerate(_plan_invocations(command)):
            extra = (["--set", "gamma=0.99"] if step.best_of else []) + ([step.resume] if step.resume else [])
            module_name, fn = mains.get(module, (module, "main"))
            with pytest.raises(Parsed):
                getattr(importlib.import_module(module_name), fn)(argv + (extra if i == 0 else []))
            checked += 1
    assert checked >= len(campaign.load_plan("default"))
