"""`python -m experiments.campaign run|status|pack|ingest`: every GPU result of docs/ from one
unattended command, carried home in a bundle and filed into docs/ by one more.

    run --plan default --out DIR --budget-minutes M [--detach] [--resume]
        runs the plan's steps (experiments/campaigns/<plan>.toml) in order, each a project
        command under its own wall-clock cap; skips a step that is current for this code (its
        result is in docs/ from the same task and learner code), or that cannot finish in what is
        left of M, and says so; checks with nvidia-smi that the GPU runs nothing else before each
        step; writes DIR/campaign.json and packs DIR/bundle/ after every step. --detach starts it
        in its own process session and returns at once; --resume continues a stopped campaign,
        a step that was cut through its own --resume.
    status DIR
        the steps' progress and the log's tail.
    pack DIR
        DIR/bundle/: campaign.json and the results (tables, metrics, JSON, figures, logs, the
        policy-only checkpoint of each acceptance run and grid), as at most 8 files of at most
        16 MiB each, 64 MiB in all.
    ingest BUNDLE [--docs docs] [--allow-commit]
        on a CPU machine: refuses a bundle made by other task and learner code (naming the files
        that differ) unless --allow-commit; files every finished step into docs/, stamped with the
        bundle's provenance: acceptance pages, figures and a video rendered from the policy,
        bench rows (merged on the GPU through the bench's --merge; a failed bench's measured
        sections as "partial"), sweep and study data, the results.md blocks regenerated, and
        (into the project's own docs/) the README's numbers table (experiments.numbers).

The code fingerprint (provenance.code_fingerprint) hashes the task and learner code
(provenance.CODE_DIRS, less provenance.FRONT_DOOR), Python by its syntax tree: it needs no git,
so the GPU machine's copy of the tree computes it too. A step's `uses` (env names) scopes it:
a step is current while the code it depends on (provenance.scoped) is unchanged, so that work
on one task leaves the other tasks' filed results current.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import glob
import hashlib
import io
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tarfile
import time

from experiments.common import write_block
from ppo_mjx import provenance

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLANS = os.path.join(ROOT, "experiments", "campaigns")
KINDS = ("acceptance", "sweep", "points", "bench", "studies", "report2", "gait")
STATUSES = ("pending", "running", "done", "cut", "failed", "skipped", "current")
STEPS_DATA = os.path.join("data", "campaign", "steps.json")  # under docs/: what each ingested step was
BEGIN, END = "<!-- campaign -->", "<!-- /campaign -->"
GAIT_BEGIN, GAIT_END = "<!-- gait -->", "<!-- /gait -->"  # results.md's gait study section
GRACE_S = 45.0  # after a step's cap: SIGTERM (it checkpoints), then SIGKILL this much later


@dataclasses.dataclass(frozen=True)
class Limits:
    """What a bundle may hold: the device tool's limits on the files it brings back."""

    files: int = 8
    file_bytes: int = 16 * 2**20
    total_bytes: int = 64 * 2**20


@dataclasses.dataclass(frozen=True)
class Step:
    """One GPU step of a plan. `command` is a project command; `{out}` is the step's directory
    (DIR/name) and `{dir}` the campaign's. `minutes` is its wall-clock cap; `resume` the flag
    that continues it when it was cut; `after` a step that must be done first; `best_of` a sweep
    step whose best point's grid values are appended as `--set`; `seed_docs` files of docs/
    copied into `{out}` before it runs (the bench's --merge reads them there); `uses` the envs its
    result depends on (none: all of them), which scope when it counts as current."""

    name: str
    kind: str
    command: str
    minutes: float
    what: str = ""
    resume: str = ""
    after: str = ""
    best_of: str = ""
    seed_docs: tuple[str, ...] = ()
    uses: tuple[str, ...] = ()

    def argv(self, campaign_dir: str, resuming: bool = False, best_dir: str | None = None) -> list[str]:
        """The step's command line; `best_dir` the directory whose best.json the `best_of`
        point comes from (default: that step's directory in this campaign)."""
        text = self.command.format(out=os.path.join(campaign_dir, self.name), dir=campaign_dir)
        argv = shlex.split(text)
        if argv and argv[0] in ("python", "python3"):
            argv[0] = sys.executable
        if self.best_of:
            argv += best_point_args(best_dir or os.path.join(campaign_dir, self.best_of))
        if resuming and self.resume:
            argv += shlex.split(self.resume)
        return argv


def load_plan(plan: str) -> list[Step]:
    """The steps of `plan` (a name in experiments/campaigns/ or a .toml path), checked: every
    error names the step and field and the allowed values."""
    import tomllib

    path = plan if plan.endswith(".toml") else os.path.join(PLANS, f"{plan}.toml")
    if not os.path.exists(path):
        names = sorted(f[:-5] for f in os.listdir(PLANS) if f.endswith(".toml"))
        raise ValueError(f"--plan {plan!r}: no such plan; allowed: {', '.join(names)} or a .toml path")
    with open(path, "rb") as f:
        raw = tomllib.load(f).get("step", [])
    fields = {f.name for f in dataclasses.fields(Step)}
    steps: list[Step] = []
    for i, s in enumerate(raw):
        where = f"{path}: step {i + 1} ({s.get('name', '?')})"
        unknown = sorted(set(s) - fields)
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}; allowed: {sorted(fields)}")
        missing = [k for k in ("name", "kind", "command", "minutes") if k not in s]
        if missing:
            raise ValueError(f"{where}: missing field(s) {missing}")
        if s["kind"] not in KINDS:
            raise ValueError(f"{where}: kind {s['kind']!r}; allowed: {', '.join(KINDS)}")
        if not (isinstance(s["minutes"], (int, float)) and 0 < s["minutes"] < 1e4):
            raise ValueError(f"{where}: minutes {s['minutes']!r}; allowed: a number of minutes > 0")
        if not s["name"].replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"{where}: name {s['name']!r}; allowed: letters, digits, '_' and '-'")
        known = {t.name for t in steps}
        for ref in ("after", "best_of"):
            if s.get(ref) and s[ref] not in known:
                raise ValueError(f"{where}: {ref} {s[ref]!r} is not an earlier step; allowed: {sorted(known)}")
        if s["name"] in known:
            raise ValueError(f"{where}: the name {s['name']!r} is used twice")
        uses = s.get("uses", [])
        envs = provenance.task_modules()
        if not (isinstance(uses, list) and all(u in envs for u in uses)):
            raise ValueError(f"{where}: uses {uses!r}; allowed: a list of env names from {sorted(envs)}")
        steps.append(
            Step(
                **{**s, "minutes": float(s["minutes"]), "seed_docs": tuple(s.get("seed_docs", ())), "uses": tuple(uses)}
            )
        )
    if not steps:
        raise ValueError(f"{path}: no [[step]] tables")
    return steps


# ------------------------------------------------------------------ provenance and the GPU


def code_differences(theirs: dict[str, str], ours: dict[str, str]) -> list[str]:
    """The files where two code fingerprints differ, each with how ("changed", "only here", ...)."""
    diffs = [f"{p} (changed)" for p in sorted(set(theirs) & set(ours)) if theirs[p] != ours[p]]
    diffs += [f"{p} (only in the bundle)" for p in sorted(set(theirs) - set(ours))]
    return diffs + [f"{p} (only here)" for p in sorted(set(ours) - set(theirs))]


def code_id(fingerprint: dict[str, str]) -> str:
    """One short hash of a fingerprint."""
    return hashlib.sha256(json.dumps(fingerprint, sort_keys=True).encode()).hexdigest()[:16]


def device_name(gpu: dict) -> str:
    """A step's device in words: the GPU(s) nvidia-smi names, or "cpu"."""
    names = sorted({g.split(",")[0].strip() for g in gpu.get("gpus", [])})
    return f"{len(gpu['gpus'])} x {', '.join(names)} (gpu)" if names else "cpu"


def now_iso() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def commit() -> str:
    return provenance.commit()


def best_point_args(sweep_dir: str) -> list[str]:
    """`--set KEY=VALUE` for each grid axis of a sweep's best point (its best.json)."""
    path = os.path.join(sweep_dir, "best.json")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: the sweep this step takes its best point from has not written it")
    best = json.load(open(path))
    return [a for k, v in best["values"].items() for a in ("--set", f"{k}={v}")]


# ------------------------------------------------------------------ the record


def record_path(out: str) -> str:
    return os.path.join(out, "campaign.json")


def read_record(out: str) -> dict:
    if not os.path.exists(record_path(out)):
        raise FileNotFoundError(f"{out!r} holds no campaign (no campaign.json)")
    return json.load(open(record_path(out)))


def write_record(out: str, record: dict) -> None:
    """campaign.json, written whole into a temporary file and renamed (a kill never leaves half)."""
    tmp = record_path(out) + ".tmp"
    with open(tmp, "w") as f:
        json.dump(record, f, indent=1)
    os.replace(tmp, record_path(out))


def new_record(plan: str, steps: list[Step], out: str, budget_minutes: float) -> dict:
    fp = provenance.code_fingerprint()
    return {
        "plan": plan,
        "out": os.path.abspath(out),
        "created": now_iso(),
        "commit": commit(),
        "code": fp,
        "code_id": code_id(fp),
        "budget_minutes": budget_minutes,
        "parts": [],
        "steps": [
            {
                "name": s.name,
                "kind": s.kind,
                "what": s.what,
                "minutes": s.minutes,
                "uses": list(s.uses),
                "status": "pending",
                "reason": "",
                "attempts": [],
            }
            for s in steps
        ],
    }


def current_steps(docs: str, fingerprint: dict[str, str], steps: list[Step]) -> dict[str, dict]:
    """The steps of `steps` filed in `docs` from the same code as far as each depends on it
    (its `uses`): {name: their entry}. An entry filed without its fingerprint (`code`) counts
    only where the whole code_id is the same."""
    path = os.path.join(docs, STEPS_DATA)
    filed = json.load(open(path))["steps"] if os.path.exists(path) else {}
    current = {}
    for step in steps:
        e = filed.get(step.name)
        if e is None or e["status"] != "done":
            continue
        same = (
            provenance.scoped(e["code"], step.uses) == provenance.scoped(fingerprint, step.uses)
            if e.get("code")
            else e.get("code_id") == code_id(fingerprint)
        )
        if same:
            current[step.name] = e
    return current


# ------------------------------------------------------------------ run


def log(out: str, text: str) -> None:
    """A line on the console and in OUT/campaign.log (what `status` shows)."""
    line = f"[campaign {datetime.datetime.now().strftime('%H:%M:%S')}] {text}"
    print(line, flush=True)
    with open(os.path.join(out, "campaign.log"), "a") as f:
        f.write(line + "\n")


def has_checkpoint(step_dir: str) -> bool:
    """Whether a run under `step_dir` has written a checkpoint (so its --resume can continue it)."""
    return any(
        name.isdigit()
        for d in glob.glob(os.path.join(step_dir, "**", "checkpoints"), recursive=True)
        for name in os.listdir(d)
    )


def _die_with_parent() -> None:
    """In a step's process, before it starts: SIGKILL it when the campaign dies, however it
    dies (a `kill -9` of the campaign reaches no `finally`). Without this an orphaned step
    would go on training and writing checkpoints beside the resumed campaign's copy."""
    import ctypes

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    except OSError:  # not Linux: the `finally` below still covers a campaign stopped by a signal it handles
        pass


def run_capped(argv: list[str], cap_s: float, log_path: str, env: dict) -> tuple[int, bool, float]:
    """Run `argv` in its own process group, output appended to `log_path`; at `cap_s` SIGTERM
    (the project's commands checkpoint and exit), SIGKILL GRACE_S later. (rc, was cut, wall s)."""
    t = time.time()
    with open(log_path, "a") as f:
        f.write(f"$ {shlex.join(argv)}\n")
        f.flush()
        proc = subprocess.Popen(
            argv,
            stdout=f,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        try:
            return proc.wait(timeout=max(cap_s, 1.0)), False, time.time() - t
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=GRACE_S)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            return proc.returncode, True, time.time() - t
        finally:
            if proc.poll() is None:  # this process was stopped itself: take the step down with it
                os.killpg(proc.pid, signal.SIGKILL)


def resolve_plan(plan: str) -> str:
    """`plan`, or "tiny" for "default" under PPO_MJX_TINY=1 (the CPU-sized setting, as the notebooks read it)."""
    from ppo_mjx.process import tiny

    return "tiny" if plan == "default" and tiny() else plan


def run(plan: str, out: str, budget_minutes: float, resume: bool = False, docs: str | None = None) -> dict:
    """Run the plan's steps in order into `out` within `budget_minutes` (see the module's doc)."""
    plan = resolve_plan(plan)
    steps = load_plan(plan)
    docs = docs or os.path.join(ROOT, "docs")
    if not budget_minutes > 0:
        raise ValueError(f"--budget-minutes {budget_minutes!r}: allowed: a number of minutes > 0")
    if resume:
        record = read_record(out)
        if record["plan"] != plan:
            raise ValueError(f"--resume: {out!r} ran plan {record['plan']!r}, not {plan!r}")
        known = {s["name"] for s in record["steps"]}
        record["steps"] += [
            {
                "name": s.name,
                "kind": s.kind,
                "what": s.what,
                "minutes": s.minutes,
                "status": "pending",
                "reason": "",
                "attempts": [],
            }
            for s in steps
            if s.name not in known
        ]
    else:
        if os.path.exists(record_path(out)):
            raise FileExistsError(f"--out {out!r} already holds a campaign; continue it with --resume, or pick another")
        os.makedirs(out, exist_ok=True)
        record = new_record(plan, steps, out, budget_minutes)
    deadline = time.time() + budget_minutes * 60
    record["parts"].append({"started": now_iso(), "budget_minutes": budget_minutes, "commit": commit()})
    write_record(out, record)
    current = current_steps(docs, record["code"], steps)
    env = dict(os.environ, PPO_MJX_COMMIT=record["commit"].split("+")[0], PYTHONUNBUFFERED="1")
    by_name = {s["name"]: s for s in record["steps"]}
    for step in steps:
        rec = by_name[step.name]
        rec.setdefault("uses", list(step.uses))
        if rec["status"] in ("done", "current"):
            continue
        left = deadline - time.time()
        resuming = (
            rec["status"] in ("running", "cut") and bool(step.resume) and has_checkpoint(os.path.join(out, step.name))
        )
        if step.name in current:
            rec.update(status="current", reason=f"filed in docs/ from this code on {current[step.name]['date']}")
        elif step.after and by_name[step.after]["status"] != "done":
            rec.update(
                status="skipped", reason=f"needs step {step.after!r} done (it is {by_name[step.after]['status']})"
            )
        elif step.best_of and by_name[step.best_of]["status"] not in ("done", "cut", "current"):
            rec.update(status="skipped", reason=f"needs step {step.best_of!r}'s best point")
        elif step.minutes * 60 > left:
            rec.update(status="skipped", reason=f"needs {step.minutes:g} min, {max(left, 0) / 60:.1f} min left")
        else:
            step_dir = os.path.join(out, step.name)
            if not resuming and os.path.exists(step_dir):  # an earlier attempt's files are kept, never written over
                os.replace(step_dir, f"{step_dir}.attempt{len(rec['attempts'])}")
            os.makedirs(step_dir, exist_ok=True)
            for rel in step.seed_docs:
                if os.path.exists(os.path.join(docs, rel)) and not resuming:
                    shutil.copy(os.path.join(docs, rel), os.path.join(step_dir, os.path.basename(rel)))
            gpu = provenance.gpu_check()
            try:
                # a sweep filed in docs/ from this code gives its best point from there
                best_dir = (
                    os.path.join(docs, "data", "campaign", step.best_of)
                    if step.best_of and by_name[step.best_of]["status"] == "current"
                    else None
                )
                argv = step.argv(out, resuming, best_dir)
            except FileNotFoundError as e:
                rec.update(status="skipped", reason=str(e))
                log(out, f"{step.name}: skipped ({rec['reason']})")
                write_record(out, record)
                continue
            attempt = {
                "started": now_iso(),
                "command": shlex.join(["python"] + argv[1:]),
                "gpu": gpu,
                "device": device_name(gpu),
                "commit": record["commit"],
                "resumed": resuming,
            }
            rec["attempts"].append(attempt)
            rec.update(status="running", reason="", results=step.name)
            write_record(out, record)
            log(
                out,
                f"{step.name}: start ({step.minutes:g} min cap, {left / 60:.1f} min left; GPU "
                f"{'to itself' if gpu['exclusive'] else gpu.get('note') or 'SHARED: ' + '; '.join(gpu['processes'])})",
            )
            rc, cut, wall = run_capped(argv, min(step.minutes * 60, left), os.path.join(step_dir, "log.txt"), env)
            attempt.update(ended=now_iso(), wall_s=round(wall, 1), rc=rc, gpu_after=provenance.gpu_check())
            rec["wall_s"] = round(sum(a.get("wall_s", 0) for a in rec["attempts"]), 1)
            rec["status"] = "cut" if cut else ("done" if rc == 0 else "failed")
            if rec["status"] == "failed":
                rec["reason"] = f"exit {rc}; see {step.name}/log.txt"
        log(out, f"{step.name}: {rec['status']}" + (f" ({rec['reason']})" if rec["reason"] else ""))
        write_record(out, record)
        pack(out)
    record["parts"][-1]["ended"] = now_iso()
    write_record(out, record)
    pack(out)
    return record


def detach(argv: list[str], out: str) -> int:
    """Start `python -m experiments.campaign ARGV` in its own process session (its output in
    OUT/campaign.out, its log in OUT/campaign.log); returns its pid at once."""
    os.makedirs(out, exist_ok=True)
    logf = open(os.path.join(out, "campaign.out"), "a")  # the process's own output (tracebacks)
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.campaign", *argv],
        stdout=logf,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        cwd=ROOT,
        start_new_session=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    with open(os.path.join(out, "campaign.pid"), "w") as f:
        f.write(str(proc.pid))
    return proc.pid


def status_text(out: str, tail: int = 15) -> str:
    record = read_record(out)
    lines = [
        f"campaign {record['plan']} in {out} (commit {record['commit'][:12]}, code {record['code_id']})",
        f"{'step':24} {'status':8} {'wall s':>7}  reason",
    ]
    for s in record["steps"]:
        lines.append(f"{s['name']:24} {s['status']:8} {s.get('wall_s', ''):>7}  {s['reason']}")
    pid_path = os.path.join(out, "campaign.pid")
    if os.path.exists(pid_path):
        pid = int(open(pid_path).read())
        alive = os.path.exists(f"/proc/{pid}") and "zombie" not in _proc_state(pid)
        lines.append(f"process {pid}: {'running' if alive else 'ended'}")
    log_path = os.path.join(out, "campaign.log")
    if os.path.exists(log_path):
        lines += ["--- campaign.log (tail)"] + open(log_path).read().splitlines()[-tail:]
    running = [s for s in record["steps"] if s["status"] == "running"]
    if running and os.path.exists(os.path.join(out, running[0]["name"], "log.txt")):
        step_log = open(os.path.join(out, running[0]["name"], "log.txt"), errors="replace").read().splitlines()
        lines += [f"--- {running[0]['name']}/log.txt (tail)"] + step_log[-tail:]
    return "\n".join(lines)


def _proc_state(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/status").read().lower()
    except OSError:
        return "zombie"


# ------------------------------------------------------------------ pack

RESULT_SUFFIXES = (".md", ".json", ".csv", ".png", ".txt", ".log")


def bundle_members(out: str) -> tuple[list[str], list[str]]:
    """(results, policies): files of `out` to bundle, relative to it. Results are every step's
    tables, metrics, JSON, figures and logs (not its full training states or TensorBoard
    events); policies are the latest checkpoint of each step's run directories, without its
    `state` item (the full training state)."""
    results, policies = [], []
    for root, dirs, files in os.walk(out):
        rel_root = os.path.relpath(root, out)
        if rel_root.split(os.sep)[0] == "bundle":
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if d not in ("tb", "checkpoints"))
        results += sorted(
            os.path.normpath(os.path.join(rel_root, f))
            for f in files
            if f.endswith(RESULT_SUFFIXES) and f not in ("campaign.json",)
        )
        if os.path.isdir(os.path.join(root, "checkpoints")):
            steps = sorted(int(s) for s in os.listdir(os.path.join(root, "checkpoints")) if s.isdigit())
            if steps:
                ck = os.path.join(root, "checkpoints", str(steps[-1]))
                for r, _, fs in os.walk(ck):
                    parts = os.path.relpath(r, ck).split(os.sep)
                    if parts[0] != "state":
                        policies += [os.path.normpath(os.path.relpath(os.path.join(r, f), out)) for f in fs]
    return results, policies


def pack(out: str, limits: Limits = Limits()) -> list[str]:
    """Write OUT/bundle/: campaign.json and bundle.tar.gz split into parts of at most
    limits.file_bytes, at most limits.files files and limits.total_bytes in all. Policies are
    left out first, then the largest results, when the bundle would be too large; what was
    left out is listed in the bundle's manifest.json. Returns the bundle's files."""
    results, policies = bundle_members(out)
    max_parts = limits.files - 1  # one file is campaign.json
    budget = min(limits.total_bytes - os.path.getsize(record_path(out)), max_parts * limits.file_bytes) - 2**16
    size = lambda rel: os.path.getsize(os.path.join(out, rel))
    kept, left_out = [], []
    for group in (results, policies):  # results first: a policy without its run's tables is of no use
        for rel in sorted(group, key=size):
            if sum(size(r) for r in kept) + size(rel) <= budget * 0.95:  # gzip adds < 1% to what it cannot shrink
                kept.append(rel)
            else:
                left_out.append(rel)
    manifest = {"created": now_iso(), "files": len(kept), "left_out": left_out}
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        data = json.dumps(manifest, indent=1).encode()
        info = tarfile.TarInfo("manifest.json")
        info.size, info.mtime = len(data), int(time.time())
        tar.addfile(info, io.BytesIO(data))
        for rel in kept:
            tar.add(os.path.join(out, rel), arcname=rel)
    blob = buf.getvalue()
    parts = [blob[i : i + limits.file_bytes] for i in range(0, len(blob), limits.file_bytes)] or [b""]
    if len(parts) > max_parts:
        raise RuntimeError(f"bundle of {len(blob)} bytes needs {len(parts)} parts, more than {max_parts}")
    bundle = os.path.join(out, "bundle")
    tmp = bundle + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    for i, part in enumerate(parts):
        with open(os.path.join(tmp, f"bundle.tar.gz.{i:02d}"), "wb") as f:
            f.write(part)
    shutil.copy(record_path(out), os.path.join(tmp, "campaign.json"))
    shutil.rmtree(bundle, ignore_errors=True)
    os.replace(tmp, bundle)
    return sorted(os.listdir(bundle))


# ------------------------------------------------------------------ ingest


def unpack(bundle: str, into: str) -> dict:
    """Extract BUNDLE (a directory of campaign.json and bundle.tar.gz.NN) into `into`; returns
    the campaign record."""
    record = json.load(open(os.path.join(bundle, "campaign.json")))
    parts = sorted(glob.glob(os.path.join(bundle, "bundle.tar.gz.*")))
    if not parts:
        raise FileNotFoundError(f"{bundle!r}: no bundle.tar.gz.NN parts")
    blob = b"".join(open(p, "rb").read() for p in parts)
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        tar.extractall(into, filter="data")
    return record


def stamp(record: dict, step: dict) -> str:
    """One line of provenance for a filed step: its date, commit, command, device and whether
    the GPU ran anything else, from the bundle."""
    a = step["attempts"][-1]
    alone = provenance.gpu_words(a["gpu"]) + (
        f"; after it: {provenance.gpu_words(a['gpu_after'])}"
        if a.get("gpu_after", a["gpu"])["exclusive"] is False
        else ""
    )
    resumed = f", {len(step['attempts'])} attempts (resumed)" if len(step["attempts"]) > 1 else ""
    sha, dirty, _ = record["commit"].partition("+")
    return (
        f"{a['started'][:10]}, commit {sha[:12]}{'+dirty' if dirty else ''}, `{a['command']}`, {a['device']}; {alone}; "
        f"{step.get('wall_s', a.get('wall_s'))} s{resumed}; campaign bundle {record['code_id']}"
    )


def headline(kind: str, step_dir: str) -> str:
    """The step's result in a few words, read from its files."""
    if kind == "acceptance" and os.path.exists(os.path.join(step_dir, "acceptance.json")):
        r = json.load(open(os.path.join(step_dir, "acceptance.json")))
        met = r["first_met"]
        when = f"first at {met['wall_s'] / 60:.2f} min" if met and met.get("wall_s") is not None else "not reached"
        final = r["final"]
        return (
            f"**{'met' if r['passed'] else 'not met'}**: {r['metric']} ≥ {r['threshold']:g} {when}; final "
            f"{r['metric']} {final[r['metric']]:.3g} at {final['wall_s'] / 60 if final.get('wall_s') else float('nan'):.2f} min "
            f"(update {final['update']})"
        )
    if kind == "sweep" and os.path.exists(os.path.join(step_dir, "best.json")):
        b = json.load(open(os.path.join(step_dir, "best.json")))
        return "best point (by training return): " + ", ".join(f"{k}={v}" for k, v in b["values"].items())
    if kind == "bench":
        return "rows merged into [benchmarks.md](benchmarks.md)"
    if kind == "gait" and os.path.exists(os.path.join(step_dir, "claims.json")):
        return "; ".join(
            f"{c['claim']}: **{c['verdict']}**"
            for c in json.load(open(os.path.join(step_dir, "claims.json")))["claims"]
        )
    return "see the page"


STUDY_DATA = ("summary.json", "claims.json", "best.json", "summary.md")  # filed per study of a studies step


def file_step(kind: str, name: str, src: str, docs: str, line: str, video_steps: int | None) -> list[str]:
    """File one finished step's results from `src` into `docs`; returns the paths written."""
    written = []
    page_dir, data_dir = os.path.join(docs, "campaign"), os.path.join(docs, "data", "campaign", name)
    os.makedirs(page_dir, exist_ok=True)
    os.makedirs(data_dir, exist_ok=True)
    for f in sorted(os.listdir(src)):
        if f.endswith((".json", ".csv", ".md", ".txt")) and os.path.isfile(os.path.join(src, f)):
            shutil.copy(os.path.join(src, f), data_dir)
            written.append(os.path.join(data_dir, f))
    body = ""
    if kind == "acceptance":
        body = open(os.path.join(src, "acceptance.md")).read()
        fig = os.path.join(docs, "figures", f"campaign_{name}.png")
        os.makedirs(os.path.dirname(fig), exist_ok=True)
        shutil.copy(os.path.join(src, "acceptance.png"), fig)
        written.append(fig)
        body += f"\n![{name}](../figures/campaign_{name}.png)\n"
        if video_steps != 0:
            video = os.path.join(docs, "videos", f"{name}.mp4")
            render_video(src, video, video_steps)
            written.append(video)
            body += f"\nVideo of the deterministic policy (rendered on CPU from the bundle's checkpoint): [../videos/{name}.mp4](../videos/{name}.mp4)\n"
    elif kind == "sweep" and os.path.exists(os.path.join(src, "summary.md")):
        body = open(os.path.join(src, "summary.md")).read()
    elif kind == "points":
        text = open(os.path.join(src, "log.txt"), errors="replace").read()
        body = "\n".join(l for l in text.splitlines() if l.startswith("|")) + "\n"
    elif kind == "bench":
        for f in sorted(
            glob.glob(os.path.join(src, "benchmarks*.json")) + glob.glob(os.path.join(src, "benchmarks*.md"))
        ):
            shutil.copy(f, docs)
            written.append(os.path.join(docs, os.path.basename(f)))
        body = "Rows merged into [../benchmarks.md](../benchmarks.md) through the bench's `--merge`.\n"
    elif kind == "studies":
        from experiments import report

        report.main([src, "--out", os.path.join(docs, "results.md")])
        for study in sorted(os.listdir(src)):  # each study's verdict inputs (per-seed claims), not its curves
            if study != "all" and os.path.exists(os.path.join(src, study, "summary.json")):
                os.makedirs(os.path.join(data_dir, study), exist_ok=True)
                for f in STUDY_DATA:
                    if os.path.exists(os.path.join(src, study, f)):
                        shutil.copy(os.path.join(src, study, f), os.path.join(data_dir, study))
                        written.append(os.path.join(data_dir, study, f))
        body = (
            "Report 1's sections of [../results.md](../results.md) regenerated from this step's studies; "
            f"each study's {', '.join(STUDY_DATA)} are in [../data/campaign/{name}/](../data/campaign/{name}/).\n"
        )
    elif kind == "report2":
        from experiments import report2

        report2.main(
            sorted(os.path.join(src, d) for d in os.listdir(src) if os.path.isdir(os.path.join(src, d)))
            + ["--out", os.path.join(docs, "results.md"), "--update-docs"]
        )
        body = "Report 2's block of [../results.md](../results.md) decided again with this step's studies.\n"
    elif kind == "gait":
        from experiments import gait_study

        claims_file = os.path.join(docs, "data", "gait_claims.json")
        shutil.copy(os.path.join(src, "claims.json"), claims_file)
        body = open(os.path.join(src, "gait.md")).read()
        if video_steps != 0:
            video, frames = os.path.join(docs, "videos", f"{name}.mp4"), os.path.join(docs, "figures", f"{name}.png")
            gait_study.render(src, video, frames, video_steps)
            written += [video, frames]
            body += (
                f"\n![both gaits, seed 0](../figures/{name}.png)\n\nSide by side (report reward left), rendered "
                f"on CPU from the bundle's checkpoints: [../videos/{name}.mp4](../videos/{name}.mp4)\n"
            )
        section = body.replace("](../", "](")  # results.md sits one level up from campaign/
        write_block(
            os.path.join(docs, "results.md"),
            GAIT_BEGIN,
            GAIT_END,
            f"{GAIT_BEGIN}\n### Gait study: the biped's gait reward against the report's (issue 44)\n\n"
            f"{section}\nFrom: {line}\n{GAIT_END}",
        )
        written.append(claims_file)
    page = os.path.join(page_dir, f"{name}.md")
    with open(page, "w") as f:
        f.write(f"# Campaign step `{name}` ({kind})\n\nFrom: {line}\n\n{body}")
    return written + [page]


def render_video(run_dir: str, path: str, steps: int | None) -> None:
    """A video of the run's deterministic policy, rendered on this machine from its checkpoint."""
    from ppo_mjx import process

    process.configure()
    from ppo_mjx.evaluate import evaluate, load_policy

    policy = load_policy(run_dir)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    evaluate(policy, steps=steps or int(policy.env.episode_length), episodes=1, video=path)


def campaign_block(filed: dict) -> str:
    lines = [
        BEGIN,
        "### GPU campaign steps (generated by `python -m experiments.campaign ingest`)",
        "",
        "| step | what | status | result | provenance |",
        "|---|---|---|---|---|",
    ]
    for name, e in filed.items():
        lines.append(f"| [{name}](campaign/{name}.md) | {e['what']} | {e['status']} | {e['headline']} | {e['line']} |")
    return "\n".join(lines + ["", END])


FINISHED = {"acceptance": "[acceptance] wrote ", "bench": "[bench] wrote "}  # the kind's last line when it ends


def finished_before_cut(step: dict, step_dir: str) -> bool:
    """Whether a step that was cut at its cap had already written its whole result: its log
    holds the kind's closing line (printed after the last file is written), so the cut only
    stopped the process's exit."""
    marker = FINISHED.get(step["kind"])
    log_path = os.path.join(step_dir, "log.txt")
    if step["status"] != "cut" or marker is None or not os.path.exists(log_path):
        return False
    return any(line.startswith(marker) for line in open(log_path, errors="replace"))


def fileable(step: dict) -> bool:
    """Whether ingest may file the step: a finished one, a cut one (filed only when
    `finished_before_cut`), or a failed bench whose sections that ran to the end were merged
    into its benchmarks.json before the failure (filed as "partial", so that the step is not
    current and the next campaign runs it again)."""
    return step["status"] in ("done", "cut") or (step["status"] == "failed" and step["kind"] == "bench")


def bench_sections(step_dir: str) -> list[str]:
    """The sections a bench step measured in its run, in order: those whose rows its log printed
    (`[bench] SECTION {...}`) and whose benchmarks*.json holds them."""
    log_path = os.path.join(step_dir, "log.txt")
    if not os.path.exists(log_path) or not glob.glob(os.path.join(step_dir, "benchmarks*.json")):
        return []
    printed = [line.split()[1] for line in open(log_path, errors="replace") if line.startswith("[bench] ")]
    kept = set().union(*(json.load(open(f)) for f in glob.glob(os.path.join(step_dir, "benchmarks*.json"))))
    return [name for name in dict.fromkeys(printed) if name in kept]


def failure(step_dir: str) -> str:
    """The last error line of a step's log (an exception's `Type: message`), shortened."""
    lines = [line.strip() for line in open(os.path.join(step_dir, "log.txt"), errors="replace")]
    errors = [line for line in lines if line.partition(":")[0].endswith(("Error", "Exception"))]
    text = (errors or ["see its log.txt"])[-1]
    return f"`{text[:160]}{'...' if len(text) > 160 else ''}`"


def ingest(
    bundle: str,
    docs: str = "docs",
    allow_commit: bool = False,
    video_steps: int | None = None,
    stage: str | None = None,
) -> dict:
    """File a bundle into `docs` (see the module's doc); returns the steps filed."""
    record = json.load(open(os.path.join(bundle, "campaign.json")))
    ours = provenance.code_fingerprint()
    step_diffs = {
        s["name"]: code_differences(
            provenance.scoped(record["code"], s.get("uses", [])), provenance.scoped(ours, s.get("uses", []))
        )
        for s in record["steps"]
        if fileable(s)
    }
    diffs = list(dict.fromkeys(d for ds in step_diffs.values() for d in ds))
    if diffs and not allow_commit:
        raise ValueError(
            f"bundle {bundle!r} was made by other task and learner code than this tree's (commit "
            f"{record['commit'][:12]}), in what its steps {sorted(n for n, d in step_diffs.items() if d)} "
            f"depend on: {', '.join(diffs[:12])}{' ...' if len(diffs) > 12 else ''}; "
            "pass --allow-commit to file it anyway, marked as such"
        )
    stage = stage or os.path.join(
        ROOT, "runs", "campaigns", record["code_id"] + "-" + record["created"][:19].replace(":", "")
    )
    unpack(bundle, stage)
    path = os.path.join(docs, STEPS_DATA)
    filed = json.load(open(path)) if os.path.exists(path) else {"steps": {}}
    done = {}
    for step in record["steps"]:
        src = os.path.join(stage, step["name"])
        measured = bench_sections(src) if step["status"] == "failed" and fileable(step) else None
        complete = step["status"] == "done" or finished_before_cut(step, src)
        if not complete and not measured:
            continue
        other = step_diffs[step["name"]]
        line = (
            stamp(record, step)
            + ("; cut at its cap after its results were written" if step["status"] == "cut" else "")
            + (f"; **made by other code** ({len(other)} files differ)" if other else "")
        )
        written = file_step(step["kind"], step["name"], src, docs, line, video_steps)
        done[step["name"]] = {
            "what": step["what"],
            "kind": step["kind"],
            "status": "done" if complete else "partial",
            "date": step["attempts"][-1]["started"][:10],
            "commit": record["commit"],
            "code_id": record["code_id"] if not other else None,
            "code": record["code"] if not other else None,
            "uses": step.get("uses", []),
            "device": step["attempts"][-1]["device"],
            "exclusive": step["attempts"][-1]["gpu"]["exclusive"],
            "line": line,
            "headline": headline(step["kind"], src)
            if complete
            else f"**partial**: sections {', '.join(measured)} measured and merged; then it failed: {failure(src)}",
            "files": [os.path.relpath(w, docs) for w in written],
        }
        print(f"[campaign] filed {step['name']}: {done[step['name']]['headline']}")
    filed["steps"].update(done)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(filed, f, indent=1)
    write_block(os.path.join(docs, "results.md"), BEGIN, END, campaign_block(filed["steps"]))
    return done


# ------------------------------------------------------------------ command line


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="python -m experiments.campaign", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="verb", required=True)
    r = sub.add_parser("run", help="run a plan's GPU steps into --out")
    r.add_argument("--plan", default="default")
    r.add_argument("--out", default="runs/campaign")
    r.add_argument("--budget-minutes", type=float, default=25.0)
    r.add_argument("--detach", action="store_true", help="start in its own process session and return at once")
    r.add_argument("--resume", action="store_true", help="continue the stopped campaign in --out")
    r.add_argument("--docs", default=None, help="the docs/ whose filed steps count as current (default: the tree's)")
    s = sub.add_parser("status", help="progress and the log's tail")
    s.add_argument("dir")
    k = sub.add_parser("pack", help="write DIR/bundle/")
    k.add_argument("dir")
    i = sub.add_parser("ingest", help="file a bundle into docs/")
    i.add_argument("bundle")
    i.add_argument("--docs", default="docs")
    i.add_argument("--allow-commit", action="store_true", help="file a bundle made by other task and learner code")
    i.add_argument(
        "--video-steps", type=int, default=None, help="video length in env steps (default: one episode; 0: none)"
    )
    args = p.parse_args(argv)
    try:
        if args.verb == "run":
            load_plan(resolve_plan(args.plan))  # a bad plan is refused before anything is started or written
            if not args.budget_minutes > 0:
                p.error(f"--budget-minutes {args.budget_minutes!r}: allowed: a number of minutes > 0")
            if args.detach:
                if os.path.exists(record_path(args.out)) and not args.resume:
                    p.error(f"--out {args.out!r} already holds a campaign; continue it with --resume, or pick another")
                pid = detach([a for a in argv if a != "--detach"], args.out)
                print(f"[campaign] started process {pid}; `python -m experiments.campaign status {args.out}`")
                return
            record = run(args.plan, args.out, args.budget_minutes, args.resume, args.docs)
            print(status_text(args.out, tail=0))
            print(f"[campaign] bundle: {os.path.join(args.out, 'bundle')} ({len(record['steps'])} steps)")
        elif args.verb == "status":
            print(status_text(args.dir))
        elif args.verb == "pack":
            files = pack(args.dir)
            print(f"[campaign] {os.path.join(args.dir, 'bundle')}: {', '.join(files)}")
        else:
            done = ingest(args.bundle, args.docs, args.allow_commit, args.video_steps)
            print(f"[campaign] filed {len(done)} steps into {args.docs}")
            if os.path.abspath(args.docs) == os.path.join(ROOT, "docs"):  # the README's table reads these docs
                from experiments import numbers  # here, not at the top: numbers reads the campaign's filed steps

                numbers.main([])
                print("[campaign] README.md's numbers regenerated (python -m experiments.numbers)")
    except (ValueError, FileNotFoundError, FileExistsError) as e:
        sys.exit(f"error: {e}")


if __name__ == "__main__":
    main()
