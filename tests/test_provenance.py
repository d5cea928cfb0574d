"""ppo_mjx.provenance: the date, commit, command and device a result names."""

import datetime
import os
import shlex
import subprocess
import sys

from ppo_mjx import provenance


def test_the_commit_is_the_source_trees_and_falls_back_to_the_environment(monkeypatch, tmp_path):
    head = subprocess.run(
        ["git", "-C", provenance.ROOT, "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "-C", provenance.ROOT, "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert provenance.commit() == head + ("+dirty" if dirty else "")
    monkeypatch.setattr(provenance, "ROOT", str(tmp_path))  # a copy of the tree without git (the GPU machine)
    monkeypatch.setenv("PPO_MJX_COMMIT", "1234abcd")
    assert provenance.commit() == "1234abcd"
    monkeypatch.delenv("PPO_MJX_COMMIT")
    assert provenance.commit() == "1234abcd"  # asked once per process: a later commit does not rename a run
    provenance._commit.cache_clear()
    assert provenance.commit() == "unknown"


def test_collect_names_date_command_device_and_versions():
    made = provenance.collect()
    when = datetime.datetime.fromisoformat(made["date"])
    assert abs((datetime.datetime.now(datetime.timezone.utc) - when).total_seconds()) < 60
    assert made["command"] == shlex.join([os.path.basename(sys.orig_argv[0])] + sys.orig_argv[1:])  # as typed
    assert made["device"].endswith("(cpu)")
    assert set(made["versions"]) == {"jax", "mujoco", "python"}
    assert provenance.line(made).startswith(made["date"][:10] + ", commit ")
    assert provenance.line({**made, "commit": "0123456789abcdef+dirty"}).split(", ")[1] == "commit 0123456789ab+dirty"
