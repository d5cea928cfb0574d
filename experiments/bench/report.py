"""Markdown for docs/benchmarks.md from the benchmark's JSON results.

Text between `<!-- analysis -->` and `<!-- /analysis -->` in the existing file (the
hand-written reading of the numbers) is kept when the tables are regenerated.
"""

from __future__ import annotations

import math

MARK, END = "<!-- analysis -->", "<!-- /analysis -->"
ENVS = ("pendulum", "biped", "franka_reach", "franka_lift")
# the compile section's parts (experiments.bench.compile._PARTS), in table order
PARTS = {
    "physics": "env step",
    "rollout": "rollout",
    "update": "update",
    "update_solver_1_iteration": "update, solver 1 iteration",
    "update_1_substep": "update, 1 substep",
    "update_1_epoch_1_minibatch": "update, 1 epoch × 1 mini-batch",
}

GOALS = {
    "fused": (
        "fused/raw ≥ 0.8 on franka_reach and franka_lift (skrl presets, 4,096 envs)",
        "fails if learning (policy forward, GAE, SGD over epochs × mini-batches) costs more than 25% "
        "of the physics time of the same rollout",
    ),
    "resets": (
        "fused/raw ≥ 0.9 on franka_reach and franka_lift with the reset pool (skrl presets, 4,096 envs)",
        "fails if the policy forward and the update cost more than 10% of the rollout's env time, once "
        "the per-step reset work is gone",
    ),
    "brax": (
        "ours/Brax steps/s ≥ 1.5 on every env (the lowest of the speed table and the race; return: see the race)",
        "fails if Brax's fused scan is as fast per step, or if our return at the same wall-clock is lower",
    ),
    "race": (
        "ours reaches the race's return threshold at least as fast as Brax (incl. compile: Brax / ours ≥ 1; "
        "the lower of wall-clock and Brax without its evaluation passes)",
        "fails if our return is lower at the same wall-clock; never reaching the threshold counts as infinite time",
    ),
    "sweep": (
        "vmapped 8 × 4 grid ≥ 8× faster than 32 sequential runs (512 envs per config)",
        "fails if one 512-env config already saturates the GPU, so batching 32 of them gains little",
    ),
    "compile": (
        "cold compile ≤ 30 s on every task's preset (4,096 envs)",
        "fails if XLA's compile of the fused program (unrolled solver iterations, epoch × mini-batch "
        "scans) takes longer",
    ),
    "compile_warm": (
        "warm start ≤ 5 s: a rerun's wall-clock to its first update, with both caches (rows "
        "measured before the executable cache: JAX's cache alone)",
        "fails if the caches miss (a changed program, flags or versions), or loading the stored "
        "executables takes longer",
    ),
    "compile_exe": (
        "stored executables: a warm rerun's time to its first update ≤ 1/5 of JAX's cache alone "
        "(side by side in one run; the demo preset's row is the CPU goal)",
        "fails if the executable cache misses, or if building the envs and the first update itself "
        "dominate once tracing and lowering are skipped",
    ),
}


def _f(x, nd=3):
    if x is None:
        return "–"
    if isinstance(x, (int,)) or (isinstance(x, float) and abs(x) >= 1000):
        return f"{x:,.0f}"
    return f"{x:.{nd}g}"


def _stamp(res: dict, section: str) -> str:
    """' (earlier run: DEVICE, DATE[, note])' when a merged section came from another run."""
    m = res.get("measured", {}).get(section)
    if not m or m == res["info"]:
        return ""
    note = f", {m['note']}" if m.get("note") else ""
    return f" (earlier run: {m['device']}, {m['date']}{note})"


def _race_ratio(race: dict, brax_key: str = "time_to_threshold_s") -> float:
    """Brax's time to the threshold (`brax_key`) over ours (inf: only we reached it; 0: only
    Brax did)."""
    ours, brax = race["ours"]["time_to_threshold_s"], race["brax"][brax_key]
    if ours is None:
        return 0.0
    return float("inf") if brax is None else brax / ours


def _race_goal_ratio(race: dict) -> float:
    """The race's ratio for the goal: the lower of wall-clock and, where recorded, Brax's time
    without its evaluation passes (so Brax is not charged for how it reads its return)."""
    ratios = [_race_ratio(race)]
    if "time_to_threshold_without_evals_s" in race["brax"]:
        ratios.append(_race_ratio(race, "time_to_threshold_without_evals_s"))
    return min(ratios)


def _race_caches_table(b: dict) -> list[str]:
    """The race's times to its threshold with startup included and excluded, on the cold and
    the warm cache (both sides share one JAX compilation cache; Brax without its evaluations)."""
    lines = [
        "Startup and caches: each race in a fresh process on one JAX compilation cache that both sides "
        "share, first empty (cold), then filled (warm). Startup: ours, the learner's build and its "
        "update's compile; Brax, its first report plus its first epoch's compile (estimated). Brax's times "
        "leave out its evaluation passes after the first.",
        "",
        "| cache | ours startup s | ours to threshold s (excl. startup) | Brax startup s | "
        "Brax to threshold s (excl. startup) | Brax / ours incl. startup | Brax / ours excl. startup |",
        "|---|---|---|---|---|---|---|",
    ]
    for cache, r in (("cold", b), ("warm", b["warm"])):
        ours, brax = r["ours"], r["brax"]
        incl, excl = startup_ratios(r)
        lines.append(
            f"| {cache} | {_f(ours.get('startup_s'))} | {_f(ours['time_to_threshold_s'])} "
            f"({_f(ours.get('time_to_threshold_after_startup_s'))}) | {_f(brax.get('startup_s'))} | "
            f"{_f(brax.get('time_to_threshold_without_evals_s'))} "
            f"({_f(brax.get('time_to_threshold_after_startup_s'))}) | {_f(incl)} | {_f(excl)} |"
        )
    return lines + [""]


def _ratio(brax: float | None, ours: float | None) -> float | None:
    """Brax's time over ours (> 1: ours is faster); None where either never reached the threshold."""
    return brax / ours if brax is not None and ours is not None and ours > 0 else None


def startup_ratios(race: dict) -> tuple[float | None, float | None]:
    """Brax / ours time to a race's threshold, startup included and excluded (Brax without its
    evaluation passes), of one race (a cold or warm one of the race section's pair)."""
    ours, brax = race["ours"], race["brax"]
    return (
        _ratio(brax.get("time_to_threshold_without_evals_s"), ours["time_to_threshold_s"]),
        _ratio(brax.get("time_to_threshold_after_startup_s"), ours.get("time_to_threshold_after_startup_s")),
    )


def _untrained_meets(race: dict) -> str | None:
    """Why a race measures no learning, or None: Brax's first evaluation, of its untrained
    policy at step 0, already meets the threshold (as when neither side learns and the common
    return is the untrained level). Its speeds still count. Our side cannot be checked the
    same way: our first return is read from training episodes, after the first updates."""
    curve = race["brax"].get("curve") or []
    if curve and curve[0][0] == 0 and math.isfinite(curve[0][2]) and curve[0][2] >= race["threshold"]:
        return (
            f"Brax's untrained policy (its evaluation at step 0, return {_f(curve[0][2])}) already meets the "
            "threshold, so the race measures no learning"
        )
    return None


def _measured(v) -> bool:
    """A goal's value counts when it is a number (inf: only we reached a threshold); None and
    NaN (e.g. a speed with too few chunks) count as not measured."""
    return v is not None and not math.isnan(v)


def _invalid(r: dict, sentence: bool = False) -> str:
    """The row's "invalid" reason (set on rows measured with a since-fixed defect; such rows
    are shown but count as not measured in the goals), or ""."""
    if "invalid" not in r:
        return ""
    return f" **Invalid:** {r['invalid']}" if sentence else f" (invalid: {r['invalid']})"


def _earlier(r: dict) -> str:
    """' (earlier run: DEVICE, DATE)' when an earlier run (--merge) measured the row, else ""."""
    m = r.get("measured")
    return f" (earlier run: {m['device']}, {m['date']})" if m else ""


def _env(r: dict) -> str:
    """The row's env, marked with where it was measured when an earlier run (--merge) did."""
    return r["env"] + _earlier(r)


def _fused_table(rows: list[dict]) -> list[str]:
    out = [
        "| env | preset | num_envs | env steps/s | ratio to raw | compile s | program MiB |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            out.append(f"| {_env(r)} | {r.get('preset', '')} | {r['num_envs']:,} | {r['error']} | | | |")
            continue
        mib = r["program_bytes"] / 2**20 if r.get("program_bytes") else None
        out.append(
            f"| {_env(r)} | {r.get('preset', '')} | {r['num_envs']:,} | {_f(r['steps_per_s'])} | "
            f"{_f(r.get('ratio_to_raw'))} | {_f(r['compile_s'])} | {_f(mib)} |"
        )
    return out


def _compiler_options(options: dict) -> str:
    """The profiled program's XLA options as a sentence ("" when none)."""
    if not options:
        return ""
    text = " Compiled with the XLA options " + ", ".join(f'`{k}="{v}"`' for k, v in options.items())
    if options.get("xla_gpu_enable_command_buffer") == "":
        text += " (command buffers off, so that every kernel keeps its HLO op in the trace)"
    return text + "."


def goals(res: dict) -> list[dict]:
    """The bench's goals measured in `res` (benchmarks.json): per goal of GOALS, in order, its
    key, text and failure mode, the counted value per label (the lowest valid measurement),
    the values as shown and the verdict (`met`: "yes", "**no**", "not measured", with gaps)."""
    races = res.get("race", [])

    def gap(r, race=False):  # why a measurement does not count: "invalid", "not a race" or None
        return "invalid" if "invalid" in r else "not a race" if race and _untrained_meets(r) else None

    measurements = {  # goal -> (label, value, gap) per measurement
        "fused": [
            (r["env"], r.get("ratio_to_raw"), None)
            for r in res.get("fused", [])
            if r["num_envs"] == 4096 and r["env"] in ("franka_reach", "franka_lift")
        ],
        "resets": [
            (r["env"], r["ratio_to_raw"]["pool"], None)
            for r in res.get("resets", [])
            if r["num_envs"] == 4096 and r["env"] in ("franka_reach", "franka_lift")
        ],
        "brax": [(r["env"], r["speedup"], gap(r)) for r in res.get("brax", []) + races if "speedup" in r],
        "race": [(b["env"], _race_goal_ratio(b), gap(b, race=True)) for b in races],
        "sweep": [("", res["sweep"]["speedup"], None)] if "sweep" in res else [],
        # lower is better: stored as limit / value, so >= 1 meets it like the other goals
        "compile": [
            (r["env"], 30.0 / r["cold_compile_s"] if r["cold_compile_s"] else None, None)
            for r in res.get("compile", [])
            if r["preset"] != "demo"
        ],
        "compile_warm": [
            (r["env"], 5.0 / r.get("warm_exe_first_update_s", r["warm_first_update_s"]), None)
            for r in res.get("compile", [])
            if r["preset"] != "demo"
        ],
        "compile_exe": [
            (f"{r['env']} ({r['preset']})", r["warm_first_update_s"] / r["warm_exe_first_update_s"], None)
            for r in res.get("compile", [])
            if "warm_exe_first_update_s" in r
        ],
    }
    labels = {
        "fused": ("franka_reach", "franka_lift"),
        "resets": ("franka_reach", "franka_lift"),
        "brax": ENVS,
        "race": ENVS,
        "sweep": ("",),
        "compile": ENVS,
        "compile_warm": ENVS,
        "compile_exe": tuple(f"{r['env']} ({r['preset']})" for r in res.get("compile", [])),
    }
    limits = {
        "fused": 0.8,
        "resets": 0.9,
        "brax": 1.5,
        "race": 1.0,
        "sweep": 8.0,
        "compile": 1.0,
        "compile_warm": 1.0,
        "compile_exe": 5.0,
    }
    rows = []
    for key, (goal, fail) in GOALS.items():
        valid = {}  # label -> the lowest valid value (every valid measurement must meet the goal)
        for label, v, why in measurements[key]:
            if _measured(v) and why is None:
                valid[label] = min(v, valid.get(label, v))
        vals = {k: valid[k] for k in labels[key] if k in valid}
        seen = {label for label, v, _ in measurements[key] if _measured(v)}
        # measured, but only by rows that do not count, grouped by why (an invalid row wins)
        why_not = {}
        for label, v, why in measurements[key]:
            if _measured(v) and why and label not in valid and why_not.get(label) != "invalid":
                why_not[label] = why
        missing = [k for k in labels[key] if k not in seen]
        shown = ", ".join(f"{k} {_f(v)}".strip() for k, v in vals.items()) or "–"
        met = ("yes" if all(v >= limits[key] for v in vals.values()) else "**no**") if vals else "not measured"
        gaps = [
            f"{why}: {', '.join(k for k in labels[key] if why_not.get(k) == why)}"
            for why in ("invalid", "not a race")
            if why in why_not.values()
        ]
        gaps += [f"not measured: {', '.join(missing)}"] if missing and missing != [""] else []
        if gaps:
            met = f"{met} where measured; {'; '.join(gaps)}" if vals else "; ".join(gaps)
        rows.append({"key": key, "goal": goal, "fail": fail, "values": vals, "shown": shown, "met": met})
    return rows


def markdown(res: dict, previous: str = "") -> str:
    info = res["info"]
    workers = res.get("args", {}).get("workers")
    out = [
        "# Benchmarks",
        "",
        f"Device: **{info['device']}** ({info['platform']}, {info['num_devices']} device(s)); JAX {info['jax']}, "
        f"MuJoCo {info['mujoco']}, MJX {info['mujoco_mjx']}, Brax {info['brax']}; {info['date']}. "
        "All numbers of a section come from one `python -m experiments.bench` process on that device; timings "
        "after compile, medians over repeats. Rerun: `make bench`.",
        "",
    ]
    if workers:
        out += [
            f"Compile times: a section's programs compile in parallel, {workers} at a time, so each compile "
            "time is an upper bound on compiling that program alone.",
            "",
        ]
    if "raw" in res:
        out += [
            f"## Raw physics (env alone, random actions, auto-reset included){_stamp(res, 'raw')}",
            "",
            "| env | num_envs | env steps/s | compile s |",
            "|---|---|---|---|",
        ]
        out += [
            f"| {_env(r)} | {r['num_envs']:,} | {_f(r['steps_per_s'])} | {_f(r['compile_s'])} |" for r in res["raw"]
        ]
        out.append("")
    if "fused" in res:
        out += [f"## Fused training (rollout + GAE + epochs × mini-batches, one program){_stamp(res, 'fused')}", ""]
        out += _fused_table(res["fused"])
        out += [
            "",
            "Where the time goes (per update, by ablation: physics alone, then the rollout with the policy, "
            "then the full update):",
            "",
            "| env | num_envs | physics s | policy forward s | GAE + SGD s | total s |",
            "|---|---|---|---|---|---|",
        ]
        for r in res["fused"]:
            b = r.get("breakdown_s_per_update")
            if b:
                out.append(
                    f"| {r['env']} | {r['num_envs']:,} | {_f(b['physics'])} | {_f(b['policy_forward_and_sampling'])} | "
                    f"{_f(b['gae_and_sgd'])} | {_f(b['total'])} |"
                )
        out.append("")
    if res.get("resets"):
        out += [
            f"## Reset pool against a fresh reset at every step{_stamp(res, 'resets')}",
            "",
            "Env steps/s of the same env and preset, side by side in this run. *Task alone*: the task's own "
            "vmapped step (no wrapper, no resets). *Raw*: the batched env as trained. *Fused*: the whole training "
            "program.",
            "",
            "| env | num_envs | task alone | raw, per-step reset | raw, pool | fused, per-step reset | fused, pool | "
            "fused/raw, per-step | fused/raw, pool | fused/task, pool | pool speedup (fused) |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in res["resets"]:
            raw, fused, ratio = r["raw_steps_per_s"], r["fused_steps_per_s"], r["ratio_to_raw"]
            out.append(
                f"| {_env(r)} | {r['num_envs']:,} | {_f(r['task_steps_per_s'])} | {_f(raw['per_step'])} | "
                f"{_f(raw['pool'])} | {_f(fused['per_step'])} | {_f(fused['pool'])} | {_f(ratio['per_step'])} | "
                f"{_f(ratio['pool'])} | {_f(r['ratio_to_task']['pool'])} | **{_f(r['fused_speedup'])}×** |"
            )
        out.append("")
    if "scaling" in res:
        out += [
            f"## Scaling curve (fused training as num_envs doubles){_stamp(res, 'scaling')}",
            "",
            "Program MiB is XLA's memory analysis of the whole program (arguments + outputs + temporaries): "
            "its peak device memory.",
            "",
        ]
        out += _fused_table(res["scaling"]) + [""]
    pr = res.get("profile")
    if pr and "error" in pr:
        out += [
            f"## Profile ({pr['env']}, {pr['num_envs']:,} envs){_stamp(res, 'profile')}",
            "",
            f"Not attributed: {pr['error']}",
            "",
        ]
    elif pr:
        out += [
            f"## Profile ({pr['env']}, {pr['preset']}, {pr['num_envs']:,} envs): device time by named scope"
            f"{_stamp(res, 'profile')}",
            "",
            "From a `jax.profiler` trace of one fused call of "
            f"{pr['updates']} updates ({pr['kernels']:,} kernel events); each kernel is charged to the "
            "`jax.named_scope` of its HLO instruction." + _compiler_options(pr.get("compiler_options") or {}),
            "",
            "| scope | s per update | share |",
            "|---|---|---|",
        ]
        out += [f"| {k} | {_f(pr['s_per_update'][k])} | {pr['fraction'][k]:.1%} |" for k in pr["s_per_update"]]
        out += [
            "",
            "Unattributed time by kind of op (s per update): "
            + ", ".join(f"`{k}` {_f(s)}" for k, s in pr.get("other_by_kind", {}).items())
            + ".",
            "",
        ]
    if "brax" in res:
        out += [
            f"## Against Brax's PPO: speed{_stamp(res, 'brax')}",
            "",
            "Both under the same config (the env's preset with Brax's PPO features: no value scaler, no value "
            "clipping, constant learning rate), env steps/s after compile.",
            "",
            "| env | num_envs | ours steps/s | Brax steps/s | ours / Brax |",
            "|---|---|---|---|---|",
        ]
        out += [
            f"| {_env(r)} | {r['num_envs']:,} | {_f(r['ours_steps_per_s'])} | {_f(r['brax_steps_per_s'])} | "
            f"**{_f(r['speedup'])}×**{_invalid(r)} |"
            for r in res["brax"]
        ]
        out.append("")
    for b in res.get("race", []):
        options = f" {b['env_options']}" if b["env_options"] else ""
        out += [
            f"## Against Brax's PPO: race to a return ({b['env']}{options}, {b['num_envs']:,} envs, "
            f"{b['total_steps']:,} steps){_earlier(b)}",
            "",
            "| | wall s (incl. compile) | final return | time to return ≥ "
            f"{_f(b['threshold'])}{' (the common return)' if b.get('threshold_rule', 'given') != 'given' else ''} (s) |",
            "|---|---|---|---|",
        ]
        for who in ("ours", "brax"):
            r = b[who]
            out.append(f"| {who} | {_f(r['wall_s'])} | {_f(r['final_return'])} | {_f(r['time_to_threshold_s'])} |")
        speed = (
            f" After compile: ours {_f(b['ours']['steps_per_s'])} env steps/s, Brax {_f(b['brax']['steps_per_s'])} "
            f"(**{_f(b['speedup'])}×**; median over the chunks between evaluations after the first)."
            if "speedup" in b
            else ""
        )
        if "time_to_threshold_without_evals_s" in b["brax"]:
            brax_t = b["brax"]["time_to_threshold_without_evals_s"]
            speed += (
                " Without Brax's evaluation passes after the first (its setup, training compile and training time), "
            )
            speed += f"Brax reached the threshold at {_f(brax_t)} s" if brax_t is not None else "Brax did not reach it"
            speed += (
                f": Brax / ours {_f(_race_ratio(b, 'time_to_threshold_without_evals_s'))}×."
                if b["ours"]["time_to_threshold_s"] is not None
                else "; nor did ours."
            )
        no_race = _untrained_meets(b)
        no_race = f" **Not a race:** {no_race}; it is left out of the race goal." if no_race else ""
        out += ["", f"{b['note']}.{speed}{_invalid(b, sentence=True)}{no_race}", ""]
        if "warm" in b:
            out += _race_caches_table(b)
    if "sweep" in res:
        s = res["sweep"]
        out += [
            f"## Sweep scaling ({s['env']}, {s['grid']}, {s['num_envs_per_config']} envs per config, "
            f"{s['updates']} updates){_stamp(res, 'sweep')}",
            "",
            "| | seconds |",
            "|---|---|",
            f"| one vmapped program | {_f(s['grid_s'])} |",
            f"| 32 runs one after another | {_f(s['sequential_s'])} |",
            f"| compile: grid / one run | {_f(s['compile_grid_s'])} / {_f(s['compile_one_s'])} |",
            "",
            f"Speedup: **{_f(s['speedup'])}×** (execution only; {_f(s['speedup_incl_compile_per_separate_run'])}× "
            "counting one compile per separate run).",
            "",
        ]
    if "compile" in res:
        out += [
            f"## Compile, per task preset, fresh processes{_stamp(res, 'compile')}",
            "",
            "| env | preset | envs | cold: compile s | cold: to first update s | warm: compile s | "
            "warm: to first update s | warm cache hits | warm + executables: to first update s "
            "(from process start) | executables loaded |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in res["compile"]:
            exe = (
                f"{_f(r['warm_exe_first_update_s'])} ({_f(r['warm_exe_from_start_s'])}) | {r['warm_exe_loaded']}"
                if "warm_exe_first_update_s" in r
                else "– | –"
            )
            out.append(
                f"| {r['env']} | {r['preset']} | {r['num_envs']:,} | {_f(r['cold_compile_s'])} | "
                f"{_f(r['cold_first_update_s'])} | {_f(r['warm_compile_s'])} | {_f(r['warm_first_update_s'])} | "
                f"{r['warm_cache_hits']} | {exe} |"
            )
        out += [
            "",
            "Compile: the seconds XLA spent compiling (JAX's backend-compile events); to first update: "
            "wall-clock from `runner.run` to the end of the first update, compile included. Warm: JAX's "
            "persistent cache filled, the executable cache off (tracing and lowering still run); warm + "
            "executables: the stored programs loaded (`ppo_mjx.compile_cache.Executable`, exported with "
            "jax.export: no tracing or lowering; XLA's compile of them is a JAX-cache hit).",
            "",
        ]
        parts = [r for r in res["compile"] if r.get("parts_compile_s")]
        if parts:
            names = list(PARTS)
            out += [
                "Where the compile goes: seconds to trace, lower and compile (cold, one fresh process per env) "
                "the parts of one update, and the whole update with a loop count cut.",
                "",
                "| env | " + " | ".join(PARTS[n] for n in names) + " |",
                "|---|" + "---|" * len(names),
            ]
            out += [
                f"| {r['env']} | " + " | ".join(_f(r["parts_compile_s"].get(n)) for n in names) + " |" for r in parts
            ]
            out.append("")
    out += ["## Goals", "", "| goal | measured | met | what would make it fail |", "|---|---|---|---|"]
    out += [f"| {g['goal']} | {g['shown']} | {g['met']} | {g['fail']} |" for g in goals(res)]
    out.append("")
    if MARK in previous and END in previous:
        out.append(previous[previous.index(MARK) : previous.index(END) + len(END)])
    else:
        out += [MARK, "## Reading the numbers", "", "(to be written after a GPU run)", END]
    return "\n".join(out) + "\n"
