"""Where a result came from: its date, commit, command and device, written into every run's
config.json and every study's results, so a section of docs/ can name all four.

The commit is `git rev-parse HEAD` of the source tree (with "+dirty" when tracked files differ
from it); where the tree is a copy without git (the GPU machine), the environment variable
PPO_MJX_COMMIT names it; else it is "unknown".
"""

from __future__ import annotations

import ast
import datetime
import functools
import glob
import hashlib
import os
import shlex
import subprocess
import sys

import jax

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CODE_DIRS = ("envs", "ppo_mjx")  # the task and learner code a result depends on
FRONT_DOOR = (
    "ppo_mjx/cli.py",
    "ppo_mjx/process.py",
    "ppo_mjx/notebook.py",
    "ppo_mjx/provenance.py",
    "ppo_mjx/compile_cache.py",
    "ppo_mjx/logs.py",
)  # entry points and I/O: no result depends on them
PRESETS_FILE = "ppo_mjx/presets.py"


def commit() -> str:
    """The source tree's commit, "+dirty" when its tracked files differ from it, as it was when
    this process first asked (a study asks when its first run starts): the code it runs."""
    return _commit(ROOT)


@functools.lru_cache(maxsize=None)
def _commit(root: str) -> str:
    try:
        run = lambda *a: subprocess.run(
            ["git", "-C", root, *a], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        head = run("rev-parse", "HEAD")
        return head + ("+dirty" if run("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.SubprocessError):
        return os.environ.get("PPO_MJX_COMMIT", "unknown")


def code_fingerprint(root: str = ROOT, by_bytes: bool = False) -> dict[str, str]:
    """{key: sha256} of the task and learner code under `root` (CODE_DIRS less FRONT_DOOR; MJCF
    assets included), computed without git. A Python file counts by its syntax tree without
    docstrings (reformatting, comments and docs change no result); ppo_mjx/presets.py counts
    one key per preset, `ppo_mjx/presets.py::ENV::NAME`, and one for the rest of the module, so
    that a preset added or edited for one task leaves every other task's results current.
    `by_bytes`: every file by its bytes, one key each (a hundredth of the time; any edit
    changes it), for a key that only needs to change when the code may have."""
    out = {}
    for d in CODE_DIRS:
        for path in sorted(glob.glob(os.path.join(root, d, "**", "*"), recursive=True)):
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            if not os.path.isfile(path) or "__pycache__" in rel or rel.endswith(".pyc") or rel in FRONT_DOOR:
                continue
            with open(path, "rb") as f:
                data = f.read()
            if by_bytes:
                out[rel] = hashlib.sha256(data).hexdigest()
            elif rel == PRESETS_FILE:
                out.update(_preset_digests(data))
            elif rel.endswith(".py"):
                out[rel] = _sha(_dump(_without_docstrings(ast.parse(data))))
            else:
                out[rel] = hashlib.sha256(data).hexdigest()
    return out


def scoped(fingerprint: dict[str, str], envs: tuple[str, ...] | list[str], root: str = ROOT) -> dict[str, str]:
    """The part of a fingerprint that a result on `envs` depends on: every key but the other
    task modules (envs/<module>.py, envs/assets/<module>*) and the other tasks' presets. No
    `envs`: the whole fingerprint."""
    if not envs:
        return dict(fingerprint)
    modules = task_modules(root)
    unknown = sorted(set(envs) - set(modules))
    if unknown:
        raise ValueError(f"envs {unknown}: allowed: {', '.join(sorted(modules))}")
    others = {modules[e] for e in modules} - {modules[e] for e in envs}

    def belongs_elsewhere(key: str) -> bool:
        if key.startswith(PRESETS_FILE + "::"):
            return key.split("::")[1] not in envs
        name = key.rsplit("/", 1)[-1]
        return key.startswith("envs/") and any(
            key == f"envs/{m}.py"
            or (key.startswith("envs/assets/") and (name.startswith(m + ".") or name.startswith(m + "_")))
            for m in others
        )

    return {k: v for k, v in fingerprint.items() if not belongs_elsewhere(k)}


def task_modules(root: str = ROOT) -> dict[str, str]:
    """{env name: its module's stem under envs/}, read from envs/__init__.py's _REGISTRY."""
    tree = ast.parse(open(os.path.join(root, "envs", "__init__.py"), "rb").read())
    for node in tree.body:
        target = (
            node.target
            if isinstance(node, ast.AnnAssign)
            else (node.targets[0] if isinstance(node, ast.Assign) else None)
        )
        if isinstance(target, ast.Name) and target.id == "_REGISTRY":
            return {name: path.split(":")[0].split(".")[-1] for name, path in ast.literal_eval(node.value).items()}
    raise ValueError(f"{root}/envs/__init__.py: no _REGISTRY dict")


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _dump(node) -> str:
    """A syntax tree as text, the same on every Python the project meets (3.11 here, 3.12 on
    the GPU machine): fields that are unset or empty (3.12's `type_params`) are left out."""
    if isinstance(node, ast.AST):
        fields = ((f, getattr(node, f, None)) for f in node._fields)
        return (
            f"{type(node).__name__}("
            + ", ".join(f"{f}={_dump(v)}" for f, v in fields if v is not None and v != [])
            + ")"
        )
    if isinstance(node, list):
        return "[" + ", ".join(_dump(x) for x in node) + "]"
    return repr(node)


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)
            and isinstance(node.body[0].value.value, str)
        ):
            node.body = node.body[1:] or [ast.Pass()]
    return tree


def _preset_digests(source: bytes) -> dict[str, str]:
    """presets.py's keys: each `NAME: Preset("ENV", ...)` of its PRESETS dict with every
    module-level definition it uses (transitively), and the rest of the module as one key."""
    tree = _without_docstrings(ast.parse(source))
    defined: dict[str, list[int]] = {}
    table = None
    for i, node in enumerate(tree.body):
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names = [t.id for t in targets if isinstance(t, ast.Name)]
            if "PRESETS" in names and isinstance(node.value, ast.Dict):
                table = i
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names = [node.name]
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [(a.asname or a.name).split(".")[0] for a in node.names]
        else:
            names = []
        for n in names:
            defined.setdefault(n, []).append(i)
    if table is None:  # not the expected shape: the module counts whole
        return {PRESETS_FILE: _sha(_dump(tree))}

    def closure(expr: ast.AST) -> set[int]:
        seen: set[int] = set()
        todo = [expr]
        while todo:
            for n in ast.walk(todo.pop()):
                if isinstance(n, ast.Name):
                    for i in defined.get(n.id, ()):
                        if i != table and i not in seen:
                            seen.add(i)
                            todo.append(tree.body[i])
        return seen

    out, used = {}, set()
    for key, value in zip(tree.body[table].value.keys, tree.body[table].value.values):
        deps = closure(value)
        used |= deps
        env = (
            value.args[0].value
            if isinstance(value, ast.Call) and value.args and isinstance(value.args[0], ast.Constant)
            else "?"
        )
        out[f"{PRESETS_FILE}::{env}::{ast.literal_eval(key)}"] = _sha(
            _dump(value) + "".join(_dump(tree.body[i]) for i in sorted(deps))
        )
    rest = [n for i, n in enumerate(tree.body) if i != table and i not in used]
    out[PRESETS_FILE] = _sha("".join(_dump(n) for n in rest))
    return out


def command() -> str:
    """The command line that started this process, as typed (`python -m module args`)."""
    argv = list(getattr(sys, "orig_argv", sys.argv))
    argv[0] = os.path.basename(argv[0])
    return shlex.join(argv)


def device(devices=None) -> str:
    """The accelerators a run used, e.g. "1 x NVIDIA H100 80GB HBM3 (gpu)" or "2 x cpu (cpu)"."""
    devices = list(devices or jax.devices())
    kinds = sorted({d.device_kind for d in devices})
    return f"{len(devices)} x {', '.join(kinds)} ({devices[0].platform})"


def gpu_check(own: bool = False) -> dict:
    """What nvidia-smi finds: the GPUs' names and every compute process on them but this one
    (`own`: leave out this process's own entry too; else call it before JAX's first
    computation). `exclusive` is True when no other process runs there, None where there is
    no nvidia-smi (a CPU machine)."""

    def query(what: str) -> list[str]:
        out = subprocess.run(
            ["nvidia-smi", f"--query-{what}", "--format=csv,noheader"],
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout
        return [line.strip() for line in out.splitlines() if line.strip()]

    try:
        names = query("gpu=name,memory.used")
        procs = [
            p
            for p in query("compute-apps=pid,process_name,used_memory")
            if not (own and p.split(",")[0].strip() == str(os.getpid()))
        ]
    except (OSError, subprocess.SubprocessError) as e:
        return {"gpus": [], "processes": [], "exclusive": None, "note": f"nvidia-smi unavailable ({type(e).__name__})"}
    return {"gpus": names, "processes": procs, "exclusive": not procs}


def gpu_words(gpu: dict) -> str:
    """`gpu_check`'s finding in words, for a report."""
    if gpu["exclusive"] is None:
        return f"not checked ({gpu.get('note', 'no nvidia-smi')})"
    return "nothing else on the GPU (nvidia-smi)" if gpu["exclusive"] else "GPU SHARED: " + "; ".join(gpu["processes"])


def collect(devices=None) -> dict:
    """{date (UTC, ISO), commit, command, device, versions} of this process, now."""
    import mujoco

    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "commit": commit(),
        "command": command(),
        "device": device(devices),
        "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "python": sys.version.split()[0]},
    }


def line(p: dict) -> str:
    """One line for a docs section: date, commit, command, device."""
    sha, dirty, _ = p["commit"].partition("+")
    return f"{p['date'][:10]}, commit {sha[:12]}{'+' + _ if dirty else ''}, `{p['command']}`, {p['device']}"
