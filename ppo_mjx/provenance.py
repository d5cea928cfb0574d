"""Where a result came from: its date, commit, command and device, written into every run's
config.json and every study's results, so a section of docs/ can name all four.

The commit is `git rev-parse HEAD` of the source tree (with "+dirty" when tracked files differ
from it); where the tree is a copy without git (the GPU machine), the environment variable
PPO_MJX_COMMIT names it; else it is "unknown".
"""
from __future__ import annotations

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
FRONT_DOOR = ("ppo_mjx/cli.py", "ppo_mjx/process.py", "ppo_mjx/notebook.py", "ppo_mjx/provenance.py",
              "ppo_mjx/compile_cache.py", "ppo_mjx/logs.py")  # entry points and I/O: no result depends on them


def commit() -> str:
    """The source tree's commit, "+dirty" when its tracked files differ from it, as it was when
    this process first asked (a study asks when its first run starts): the code it runs."""
    return _commit(ROOT)


@functools.lru_cache(maxsize=None)
def _commit(root: str) -> str:
    try:
        run = lambda *a: subprocess.run(["git", "-C", root, *a], capture_output=True, text=True, timeout=10,
                                        check=True).stdout.strip()
        head = run("rev-parse", "HEAD")
        return head + ("+dirty" if run("status", "--porcelain", "--untracked-files=no") else "")
    except (OSError, subprocess.SubprocessError):
        return os.environ.get("PPO_MJX_COMMIT", "unknown")


def code_fingerprint(root: str = ROOT) -> dict[str, str]:
    """{path: sha256} of every file of the task and learner code under `root` (CODE_DIRS, less
    FRONT_DOOR; MJCF assets included), computed without git."""
    out = {}
    for d in CODE_DIRS:
        for path in sorted(glob.glob(os.path.join(root, d, "**", "*"), recursive=True)):
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            if os.path.isfile(path) and "__pycache__" not in rel and not rel.endswith(".pyc") and rel not in FRONT_DOOR:
                with open(path, "rb") as f:
                    out[rel] = hashlib.sha256(f.read()).hexdigest()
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
        out = subprocess.run(["nvidia-smi", f"--query-{what}", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=30, check=True).stdout
        return [line.strip() for line in out.splitlines() if line.strip()]

    try:
        names = query("gpu=name,memory.used")
        procs = [p for p in query("compute-apps=pid,process_name,used_memory")
                 if not (own and p.split(",")[0].strip() == str(os.getpid()))]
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

    return {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "commit": commit(), "command": command(), "device": device(devices),
            "versions": {"jax": jax.__version__, "mujoco": mujoco.__version__, "python": sys.version.split()[0]}}


def line(p: dict) -> str:
    """One line for a docs section: date, commit, command, device."""
    sha, dirty, _ = p["commit"].partition("+")
    return f"{p['date'][:10]}, commit {sha[:12]}{'+' + _ if dirty else ''}, `{p['command']}`, {p['device']}"
