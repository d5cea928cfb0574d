"""A grid sharded over two processes on localhost (jax.distributed, CPU, one device each) equals
the same grid in one process: what a run over several hosts does, without the hosts."""

import json
import os
import socket
import subprocess
import sys
import textwrap

import jax
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

RUN = textwrap.dedent("""
    import json, sys
    from ppo_mjx import process
    process.configure()
    import jax
    import numpy as np
    from ppo_mjx import cli, runner
    assert cli.init_distributed()  # what every command does with JAX_COORDINATOR_ADDRESS set
    from tests.common import TINY
    exp = runner.Experiment(env="pendulum", configs=[TINY.replace(gamma=0.9), TINY.replace(gamma=0.99)], seeds=[0],
                            grid={"gamma": [0.9, 0.99]})
    res = runner.run(exp, progress=False)
    print("RESULT", json.dumps({"devices": res.split["devices"], "value_loss": res.metrics["value_loss"].tolist(),
                                "params": [np.asarray(x).tolist() for x in jax.tree.leaves(res.states[0].params)]}))
""")


def _start(process: int, processes: int, port: int) -> subprocess.Popen:
    env = {
        **os.environ,
        "JAX_PLATFORMS": "cpu",
        "PYTHONPATH": ROOT,
        "JAX_COORDINATOR_ADDRESS": f"127.0.0.1:{port}",
        "JAX_NUM_PROCESSES": str(processes),
        "JAX_PROCESS_ID": str(process),
    }
    env["XLA_FLAGS"] = " ".join(
        f for f in env.get("XLA_FLAGS", "").split() if not f.startswith("--xla_force_host_platform_device_count")
    )  # one CPU device each
    return subprocess.Popen(
        [sys.executable, "-c", RUN], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _result(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return json.loads([line for line in out.splitlines() if line.startswith("RESULT ")][-1][len("RESULT ") :])


def test_two_processes_train_the_grid_of_one():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs = [_start(i, 2, port) for i in range(2)]
    from ppo_mjx import runner
    from tests.common import TINY

    exp = runner.Experiment(
        env="pendulum",
        configs=[TINY.replace(gamma=0.9), TINY.replace(gamma=0.99)],
        seeds=[0],
        grid={"gamma": [0.9, 0.99]},
    )
    single = runner.run(exp, progress=False, devices=jax.devices()[:1])  # the same grid in this one process
    results = [_result(p) for p in procs]
    assert [r["devices"] for r in results] == [2, 2]  # one run on each process's device
    for r in results:  # every process gathers the whole grid, equal to one process's to float tolerance
        np.testing.assert_allclose(r["value_loss"], single.metrics["value_loss"], rtol=2e-4, atol=2e-5)
        for a, b in zip(r["params"], jax.tree.leaves(single.states[0].params)):
            np.testing.assert_allclose(a, np.asarray(b), rtol=2e-4, atol=2e-5)
