"""Where the device time of the fused training program goes, from a `jax.profiler` trace.

The learner marks its parts with `jax.named_scope`: "physics" (the batched env step,
auto-reset included), "policy" (the forward pass and sampling during the rollout) and
"update" (GAE, scalers, and the epochs of SGD). XLA keeps these scopes in each HLO
instruction's `op_name` metadata. The trace's kernel events name their HLO instruction
(`hlo_op`), so each kernel's duration is charged to the scope of its instruction; for a
fusion without metadata, to the majority scope of the fused computation. Everything else
(loop bookkeeping, copies between the parts) is "other".
"""

from __future__ import annotations

import collections
import glob
import gzip
import json
import os
import re
import tempfile

import jax

SCOPES = ("physics", "policy", "update")
_COMPUTATION = re.compile(r"^(?:ENTRY )?%?([\w.\-]+) .*\{\s*$")
_INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%?([\w.\-]+) = ")
_OP_NAME = re.compile(r'op_name="([^"]*)"')
_CALLS = re.compile(r"calls=%?([\w.\-]+)")


def _scope(op_name: str) -> str | None:
    parts = op_name.split("/")
    return next((s for s in reversed(parts) if s in SCOPES), None)  # innermost marked scope


def scopes_of_instructions(hlo_text: str) -> tuple[dict[str, str], dict[str, str]]:
    """Optimised HLO text -> ({instruction: "physics" | "policy" | "update" | "other"},
    {instruction: its op_name, where it has one})."""
    own, calls, members, op_names = {}, {}, collections.defaultdict(collections.Counter), {}
    computation = None
    for line in hlo_text.splitlines():
        head = _COMPUTATION.match(line)
        if head and " = " not in line:
            computation = head.group(1)
            continue
        inst = _INSTRUCTION.match(line)
        if not inst:
            continue
        name = inst.group(1)
        op = _OP_NAME.search(line)
        scope = _scope(op.group(1)) if op else None
        if op:
            op_names[name] = op.group(1)
        own[name] = scope
        if scope and computation:
            members[computation][scope] += 1
        call = _CALLS.search(line)
        if call:
            calls[name] = call.group(1)
    out = {}
    for name, scope in own.items():
        if scope is None and name in calls and members[calls[name]]:
            scope = members[calls[name]].most_common(1)[0][0]
        out[name] = scope or "other"
    return out, op_names


def _by_kind(seconds: collections.Counter, updates: int) -> collections.Counter:
    kinds = collections.Counter()
    for op, s in seconds.items():
        kinds[re.sub(r"\.\d+$", "", op)] += s / updates
    return kinds


def _device_events(trace: dict) -> list[dict]:
    """Complete events that name an HLO op, on the GPU's processes when there are any."""
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    gpu_pids = {
        e["pid"]
        for e in events
        if e.get("ph") == "M"
        and e.get("name") == "process_name"
        and "gpu" in str(e.get("args", {}).get("name", "")).lower()
    }
    out = [
        e
        for e in events
        if e.get("ph") == "X" and "hlo_op" in e.get("args", {}) and (not gpu_pids or e["pid"] in gpu_pids)
    ]
    if not out:
        raise RuntimeError(
            "no kernel events in the trace name their HLO op (args.hlo_op); "
            f"GPU processes: {sorted(gpu_pids) or 'none'}"
        )
    return out


def profile_program(compiled, args: tuple, updates: int, trace_dir: str | None = None) -> dict:
    """Trace one call of `compiled(*args)` (already warm) that runs `updates` updates ->
    {"s_per_update": {scope: s}, "fraction": {scope: share of the traced kernel time},
    "other_by_kind": unattributed time per kind of op (name without its ".N"), costliest first,
    "top_other": the 5 costliest unattributed ops [(op, op_name, s per update)],
    "kernels": number of kernel events, "trace_dir": where the trace is}."""
    scopes, op_names = scopes_of_instructions(compiled.as_text())
    trace_dir = trace_dir or tempfile.mkdtemp(prefix="ppo_mjx_trace_")
    with jax.profiler.trace(trace_dir, create_perfetto_trace=True):
        jax.block_until_ready(compiled(*args))
    files = sorted(glob.glob(os.path.join(trace_dir, "**", "perfetto_trace.json.gz"), recursive=True))
    if not files:
        raise RuntimeError(f"no perfetto trace written under {trace_dir}")
    with gzip.open(files[-1]) as f:
        events = _device_events(json.load(f))
    seconds, other = collections.Counter(), collections.Counter()
    for e in events:
        op, dur = e["args"]["hlo_op"], float(e["dur"]) * 1e-6  # trace times are in us
        scope = scopes.get(op, "other")
        seconds[scope] += dur
        if scope == "other":
            other[op] += dur
    total = sum(seconds.values())
    keys = SCOPES + ("other",)
    return {
        "s_per_update": {k: seconds[k] / updates for k in keys},
        "fraction": {k: seconds[k] / total if total else float("nan") for k in keys},
        "other_by_kind": dict(_by_kind(other, updates).most_common(5)),
        "top_other": [(op, op_names.get(op, ""), s / updates) for op, s in other.most_common(5)],
        "kernels": len(events),
        "trace_dir": trace_dir,
    }
