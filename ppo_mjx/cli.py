"""Shared command-line pieces: --preset/--env/--set parsing into an Experiment."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import math
import os
import shlex
from typing import Any, Sequence

import jax
import numpy as np

import envs as envs_lib
from envs.base import BOOL_WORDS
from ppo_mjx import presets
from ppo_mjx.config import PPOConfig


def parse_value(text: str) -> Any:
    """CLI text -> bool / number / (low, high) range / string."""
    low = text.lower()
    if low in BOOL_WORDS and not low.isdigit():  # 1 and 0 stay numbers
        return BOOL_WORDS[low]
    if "," in text or ":" in text:
        return [parse_value(t) for t in text.replace(":", ",").split(",")]
    try:
        f = float(text)
        return int(f) if f.is_integer() and "." not in text and "e" not in low else f
    except ValueError:
        return text


def did_you_mean(name: str, names: Sequence[str]) -> str:
    """' (did you mean 'x'?)' for the closest of `names` to a misspelt `name`, else ''."""
    close = difflib.get_close_matches(name, list(names), n=2, cutoff=0.75)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""


def require(flag: str, value: Any, ok: bool, allowed: str) -> None:
    """A ValueError naming `flag`, its `value` and what is `allowed`, unless `ok`."""
    if not ok:
        raise ValueError(f"{flag} = {value!r} is invalid; allowed: {allowed}")


def number_list(flag: str, text: str, low: float | None = None) -> list[float]:
    """Comma-separated finite numbers (each > `low` when given), checked element by element."""
    values = []
    for i, part in enumerate(text.split(","), 1):
        if not part.strip():
            raise ValueError(f"{flag} {text!r}: element {i} is empty; allowed: comma-separated numbers")
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"{flag} {text!r}: element {i} ({part!r}) is not a number") from None
        allowed = "finite numbers" + (f" > {low:g}" if low is not None else "")
        if not math.isfinite(v) or (low is not None and not v > low):
            raise ValueError(f"{flag} {text!r}: element {i} ({part!r}) is invalid; allowed: {allowed}")
        values.append(v)
    return values


def unusable_number(text: str) -> str | None:
    """Why a --set value (or one element of a range) is no usable number: 'nan' is not a number
    (it compares unequal to itself, so a config holding it passes no check), '1e400' overflows
    a float (the word 'inf' is left to the field's own range check); None when it is fine."""
    for part in text.replace(":", ",").split(","):
        try:
            v = float(part)
        except ValueError:
            continue
        if math.isnan(v):
            return f"{part.strip()!r} is not a number"
        if math.isinf(v) and "inf" not in part.lower():
            return f"{part.strip()!r} overflows a float"
    return None


def split_overrides(pairs: Sequence[str], env_name: str) -> tuple[dict, dict]:
    """`key=value` pairs -> (config overrides, env options). Keys that are config fields or
    aliases go to the config; env parameters and options go to the env, and
    `reward_weights.TERM=w` sets one reward term's weight (the env checks the term); others
    are errors."""
    cfg, env_opts, given = {}, {}, {}
    env_keys = envs_lib.option_names(env_name)
    for pair in pairs:
        if "=" not in pair:
            raise ValueError(f"--set expects key=value, got {pair!r}")
        key, text = pair.split("=", 1)
        try:
            name = PPOConfig.resolve(key)
        except ValueError:
            name = key
        if name in given:
            raise ValueError(f"--set {key!r} is given twice ({given[name]!r}, then {text!r}); give it once")
        given[name] = text
        if (why := unusable_number(text)) is not None:
            raise ValueError(f"--set {key!r} = {text!r} is invalid: {why}; allowed: a finite number")
        if key.startswith("reward_weights."):
            weight = parse_value(text)
            if not isinstance(weight, (int, float)) or isinstance(weight, bool):
                raise ValueError(f"--set {key!r}: a reward weight is a number, got {text!r}")
            env_opts = envs_lib.merge_options(env_opts, envs_lib.option_override(key, float(weight)))
            continue
        try:
            PPOConfig.resolve(key)
            cfg[key] = text
        except ValueError:
            if key not in env_keys:
                fields = PPOConfig.traced_fields() + PPOConfig.static_fields()
                raise ValueError(
                    f"--set {key!r}: not a config field or an option of env {env_name!r}"
                    f"{did_you_mean(key, list(fields) + list(env_keys))}; "
                    f"config fields: {sorted(PPOConfig.traced_fields() + PPOConfig.static_fields())}; "
                    f"env options: {sorted(env_keys)}"
                ) from None
            env_opts[key] = parse_value(text)
    return cfg, env_opts


DEBUG_ENV = "PPO_MJX_DEBUG"


def _exit_at_once(code: int, line: str) -> None:
    """Print `line` to stderr and end the process without its teardown: after a Ctrl-C mid-compile,
    XLA's compile threads crash the interpreter's shutdown (rc -11), and after a disk error,
    tensorboardX's exit hooks print tracebacks of the same failure. Checkpoints are written
    synchronously, so none is in flight."""
    import sys

    print(line, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


STOPPED_AT_ONCE = (
    "[ppo_mjx] stopped at once (Ctrl-C); checkpoints already in --out are intact: "
    "continue with --resume (the same command with --resume, or train --resume DIR)"
)


def _stop_at_once_on_sigint():
    """Outside the training loop (whose handler finishes the chunk and checkpoints), Ctrl-C ends
    the process from the signal handler itself: a KeyboardInterrupt raised there can land in a
    finaliser that JAX runs while tracing, where Python prints it and goes on. Returns the
    handler it replaced (None off the main thread, where none can be set)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, lambda signum, frame: _exit_at_once(130, STOPPED_AT_ONCE))


def command(main) -> None:
    """Run an entry point's `main(argv)` as a command: a user error (bad input, a run that
    exists or is missing, a corrupt or incompatible checkpoint) prints one `error: ...` line
    and exits 1, a run stopped by Ctrl-C / SIGTERM says how to resume and exits 130; an OS
    error (its errno set: permissions, a full disk, a file where a directory should be) is one
    line naming the path. The traceback only with --debug or PPO_MJX_DEBUG=1."""
    import sys
    import traceback

    from ppo_mjx import checkpoint, runner

    argv = [a for a in sys.argv[1:] if a != "--debug"]
    debug = len(argv) < len(sys.argv) - 1 or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    previous = None if debug else _stop_at_once_on_sigint()
    try:
        main(argv)
    except runner.Interrupted as e:
        print(f"[ppo_mjx] {e}", file=sys.stderr)
        sys.exit(130)
    except KeyboardInterrupt:  # a second Ctrl-C in the training loop, or any one with --debug
        if debug:
            traceback.print_exc()
        _exit_at_once(130, STOPPED_AT_ONCE)
    except OSError as e:
        if e.errno is None and isinstance(e, (FileExistsError, FileNotFoundError)):  # raised by us: a message
            if debug:
                raise
            sys.exit(f"error: {e}")
        if debug:
            traceback.print_exc()
        where = f" {e.filename!r}" if e.filename else ""
        _exit_at_once(
            1,
            f"error: cannot write or read{where}: {e.strerror or e} (a path of --out, --video or "
            "--compile-cache; checkpoints already written are intact)",
        )
    except (ValueError, checkpoint.CheckpointError) as e:
        if debug:
            raise
        sys.exit(f"error: {e}")
    finally:
        if previous is not None:
            import signal

            signal.signal(signal.SIGINT, previous)


def parse_args(parser: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    """Every entry point's parse: adds --compile-cache, parses `argv`, then turns JAX's
    persistent compilation cache on (`ppo_mjx.compile_cache`), so a rerun loads its programs."""
    from ppo_mjx import compile_cache

    parser.add_argument(
        "--compile-cache",
        default=None,
        metavar="DIR|off",
        help=f"persistent compilation cache (default ${compile_cache.ENV_VAR}, else "
        f"{compile_cache.default_dir()}; off: none)",
    )
    args = parser.parse_args(argv)
    for flag in ("out", "compile_cache"):
        path = getattr(args, flag, None)
        if isinstance(path, str) and path != "off" and os.path.exists(path) and not os.path.isdir(path):
            parser.error(f"--{flag.replace('_', '-')} {path!r} is a file; allowed: a directory (new or existing)")
    if isinstance(getattr(args, "out", None), str):
        inside = os.path.abspath(args.out)
        while os.path.dirname(inside) != inside:
            if os.path.basename(inside) == "checkpoints" and os.path.exists(
                os.path.join(os.path.dirname(inside), "config.json")
            ):
                parser.error(
                    f"--out {args.out!r} lies inside the checkpoints of the run in {os.path.dirname(inside)!r}; "
                    "allowed: a directory outside any run's checkpoints/"
                )
            inside = os.path.dirname(inside)
    init_distributed()
    compile_cache.enable(args.compile_cache)
    return args


def init_distributed() -> bool:
    """With $JAX_COORDINATOR_ADDRESS set, join a run over several hosts (jax.distributed) as
    process $JAX_PROCESS_ID of $JAX_NUM_PROCESSES, before JAX starts its backend; every
    command does this, so one command per host starts a sharded sweep. Returns whether it did."""
    address = os.environ.get("JAX_COORDINATOR_ADDRESS")
    if not address:
        return False
    import jax

    try:
        processes, process = int(os.environ["JAX_NUM_PROCESSES"]), int(os.environ["JAX_PROCESS_ID"])
    except (KeyError, ValueError):
        raise ValueError(
            "JAX_COORDINATOR_ADDRESS is set: JAX_NUM_PROCESSES and JAX_PROCESS_ID must be integers too, "
            f"got {os.environ.get('JAX_NUM_PROCESSES')!r} and {os.environ.get('JAX_PROCESS_ID')!r}"
        ) from None
    jax.distributed.initialize(coordinator_address=address, num_processes=processes, process_id=process)
    return True


def add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default=None, help=f"named preset: {', '.join(sorted(presets.PRESETS))}")
    parser.add_argument("--env", default=None, help=f"env name: {', '.join(envs_lib.names())}")
    parser.add_argument("--num-envs", type=int, default=None)
    parser.add_argument("--total-steps", type=int, default=None)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config field (e.g. gamma=0.99, lr_schedule=kl_adaptive) or env option (e.g. mass=0.1,1.0)",
    )
    parser.add_argument("--out", default=None, help="run directory")
    parser.add_argument(
        "--checkpoint-every", type=int, default=None, help="checkpoint every K updates (and at the end)"
    )
    parser.add_argument(
        "--keep", type=int, default=None, help="checkpoints to keep, 0 = all (default 3, or the resumed run's)"
    )
    parser.add_argument("--max-parallel", type=int, default=None, help="cap runs per compiled program (memory)")
    parser.add_argument("--no-progress", action="store_true")


def add_study_args(parser: argparse.ArgumentParser, default_out: str, default_seeds: str, default_preset: str) -> None:
    """The arguments every multi-setting study (co-optimization, fall detection) shares."""
    parser.add_argument("--out", default=None, help=f"output directory (default {default_out})")
    parser.add_argument("--seeds", type=int, default=None, help=f"seeds per setting (default {default_seeds})")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--preset", default=None, help=f"base preset (default {default_preset})")
    parser.add_argument("--total-steps", type=int, default=None, help="env steps per seed")
    parser.add_argument("--num-envs", type=int, default=None)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config field or env option (not what the study varies)",
    )
    parser.add_argument("--eval-envs", type=int, default=None, help="evaluation envs per seed and setting")
    parser.add_argument("--tiny", action="store_true", help="CPU-sized smoke run (also PPO_MJX_TINY=1)")
    parser.add_argument("--max-parallel", type=int, default=None, help="cap runs per compiled program (memory)")
    parser.add_argument("--no-progress", action="store_true")


def add_time_budget(parser: argparse.ArgumentParser) -> None:
    """--max-minutes and --resume (flag: continue the run in --out) for grid commands."""
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop (with a checkpoint) once training, compile included, passes this; --resume continues",
    )
    parser.add_argument("--resume", action="store_true", help="continue the stopped run in --out (same arguments)")


def time_budget(args) -> float | None:
    """Seconds of --max-minutes (None: no budget); a budget must be positive."""
    if args.max_minutes is None:
        return None
    require(
        "--max-minutes",
        args.max_minutes,
        args.max_minutes > 0 and math.isfinite(args.max_minutes),
        "a finite number of minutes > 0",
    )
    return args.max_minutes * 60


def config_overrides(args, env_name: str) -> tuple[dict, dict]:
    """(config overrides, env options) from --set, --num-envs and --total-steps."""
    cfg_over, env_opts = split_overrides(args.set, env_name)
    if args.num_envs is not None:
        cfg_over["num_envs"] = args.num_envs
    if args.total_steps is not None:
        cfg_over["total_steps"] = args.total_steps
    return cfg_over, env_opts


def build(args, default_env: str = "pendulum") -> tuple[str, PPOConfig, dict]:
    """(env name, config, env options) from --preset, --env, --num-envs, --total-steps, --set."""
    preset = presets.get(args.preset) if args.preset else None
    env_name = args.env or (preset.env if preset else default_env)
    envs_lib.get_class(env_name)  # validates the name
    if preset and env_name != preset.env:  # its env options would silently not apply
        fitting = sorted(n for n, p in presets.PRESETS.items() if p.env == env_name)
        raise ValueError(
            f"--preset {args.preset!r} is for env {preset.env!r}, not --env {env_name!r}; "
            f"drop --env, or use a preset of {env_name!r}: {fitting}"
        )
    cfg_over, env_opts = config_overrides(args, env_name)
    config = preset.build_config(**cfg_over) if preset else PPOConfig().with_overrides(cfg_over)
    base = preset.env_options if preset else {}
    return env_name, config.validate(), envs_lib.merge_options(base, env_opts)  # --set weights join the preset's


def new_experiment(args, seeds: list[int]):
    """A one-config Experiment from --preset/--env/--set/... (see `build`), named after the preset."""
    from ppo_mjx import runner

    env_name, config, env_options = build(args)
    return runner.Experiment(
        env=env_name, configs=[config], seeds=seeds, env_options=env_options, name=args.preset or env_name
    )


def check_writable(path: str) -> None:
    """Refuse, before training, an output file whose directory cannot be created or written."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--video {path!r}: cannot create {folder!r} ({e.strerror})") from None
    if not os.access(folder, os.W_OK):
        raise ValueError(f"--video {path!r}: {folder!r} is not writable")


def final_metrics(result) -> dict:
    """The last update's mean return and success over runs; a run whose loss went non-finite
    makes them "diverged" (its last finished episodes' stats would otherwise pass for a result)."""
    finite = np.isfinite(result.metrics["value_loss"]) & np.isfinite(result.metrics["policy_loss"])
    keys = [k for k in ("episode_return", "success") if k in result.metrics]
    if not finite.all():
        return {k: "diverged" for k in keys}
    return {k: float(result.metrics[k][..., -1].mean()) for k in keys}


def clear_untrained_run(out: str) -> bool:
    """Take away a run directory's record of a run that never trained: one holding config.json
    but no complete checkpoint, no logged row and no sweep summary.json. Its config.json (and a
    metrics.csv without rows) is removed, a checkpoints/ holding no complete checkpoint is kept
    aside as checkpoints.incomplete; returns True. Anything else is left as it is (False)."""
    from ppo_mjx import logs, runner

    run = runner.RunDir(out)
    metrics = os.path.join(out, "metrics.csv")
    if not os.path.exists(run.config_path) or os.path.exists(os.path.join(out, "summary.json")):
        return False
    if run.checkpoint_steps() or (os.path.exists(metrics) and logs.read_rows(metrics)):
        return False
    if os.path.exists(metrics):  # a header and no row
        os.remove(metrics)
    if os.path.isdir(run.checkpoints):
        aside = run.checkpoints + ".incomplete"
        n = 1
        while os.path.exists(aside):
            n += 1
            aside = f"{run.checkpoints}.incomplete-{n}"
        os.replace(run.checkpoints, aside)
    os.remove(run.config_path)
    return True


def restart_if_never_checkpointed(out: str) -> bool:
    """For a resume of `out`: a run stopped before its first checkpoint and its first logged
    update (Ctrl-C or a kill during the first compile) holds only its config.json, which blocks
    a rerun ("already holds a run") and leaves nothing to resume from. Then it is cleared
    (`clear_untrained_run`; the run writes its config.json again from the experiment) and True
    says "train it from the start"."""
    if not clear_untrained_run(out):
        return False
    print(f"[ppo_mjx] {out} stopped before its first checkpoint: nothing to resume from; training it from the start")
    return True


@contextlib.contextmanager
def nothing_left_if_refused(out: str, resume: bool):
    """Around a fresh run into `out`: a ValueError raised before it trained (a check that needs
    the built program, e.g. a training state too large for the device's memory) takes its
    config.json away again (`clear_untrained_run`), and the directory if this run made it, so
    that the refused `--out` stays free for the corrected command."""
    made = not os.path.exists(out)
    try:
        yield
    except ValueError:
        if not resume and clear_untrained_run(out) and made and not os.listdir(out):
            os.rmdir(out)
        raise


def train_main(argv=None) -> None:
    from ppo_mjx import runner

    parser = argparse.ArgumentParser(prog="python -m ppo_mjx.train", description="Train PPO on an MJX task.")
    add_common(parser)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=1, help="number of seeds trained together (vmapped)")
    parser.add_argument(
        "--resume", default=None, metavar="DIR", help="resume the run in DIR from its latest checkpoint"
    )
    parser.add_argument("--video", default=None, metavar="MP4", help="after training, render an evaluation video")
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop (with a checkpoint) once the run's wall-clock, compile included, passes this; --resume continues",
    )
    args = parse_args(parser, argv)
    try:
        budget = time_budget(args)
    except ValueError as e:
        parser.error(str(e))

    if args.resume:
        ignored = [
            flag
            for flag, given in (
                ("--preset", args.preset),
                ("--env", args.env),
                ("--set", args.set),
                ("--num-envs", args.num_envs),
                ("--total-steps", args.total_steps),
                ("--out", args.out),
                ("--seed", args.seed != 0),
                ("--seeds", args.seeds != 1),
            )
            if given
        ]
        if ignored:
            parser.error(f"--resume DIR continues the experiment saved in DIR; {', '.join(ignored)} would be ignored")
        exp, out = runner.Experiment.load(args.resume), args.resume
        resume = not restart_if_never_checkpointed(out)
        steps = runner.RunDir(out).checkpoint_steps()
        if steps and steps[-1] >= exp.configs[0].num_updates:
            print(
                f"[ppo_mjx] {out} is finished (update {steps[-1]}/{exp.configs[0].num_updates}); nothing to train. "
                f"Evaluate it: python -m ppo_mjx.evaluate {shlex.quote(out)}"
            )
            return
    else:
        exp = new_experiment(args, [args.seed + i for i in range(args.seeds)])
        out = args.out or os.path.join("runs", f"{exp.env}-{args.seed}")
        resume = False
    cfg = exp.configs[0]
    if args.video:
        check_writable(args.video)
    print(
        f"[ppo_mjx] {exp.env}: {cfg.num_envs} envs x {cfg.rollout_length} steps, {cfg.num_updates} updates "
        f"({cfg.num_updates * cfg.batch_size:,} env steps) -> {out}"
    )
    with nothing_left_if_refused(out, resume):
        result = runner.run(
            exp,
            out,
            checkpoint_every=args.checkpoint_every,
            keep=args.keep,
            resume=resume,
            max_parallel=args.max_parallel,
            progress=not args.no_progress,
            max_seconds=budget,
        )
    print(f"[ppo_mjx] done in {result.wall_s:.1f} s; final {final_metrics(result)}")
    print(f"[ppo_mjx] wrote {out}/config.json, metrics.csv, learning_curve.png, tb/, checkpoints/")
    if args.video:
        from ppo_mjx import evaluate

        policy = evaluate.load_policy(out)
        report = evaluate.evaluate(policy, steps=policy.env.episode_length, video=args.video)
        print(evaluate.format_table(report))
        print(f"[ppo_mjx] video: {args.video}")


def evaluate_main(argv=None) -> None:
    """`python -m ppo_mjx.evaluate RUN_DIR ...`: evaluate a trained run (see ppo_mjx.evaluate)."""
    from ppo_mjx.evaluate import evaluate, evaluate_points, format_table, load_policy, points_table

    parser = argparse.ArgumentParser(prog="python -m ppo_mjx.evaluate", description="Evaluate a trained run.")
    parser.add_argument("run_dir")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--episodes", type=int, default=1, help="parallel instances")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="pin env options, e.g. mass=1.0"
    )
    parser.add_argument("--index", type=int, default=None, help="flat run index of a sweep (point * seeds + seed)")
    parser.add_argument(
        "--value",
        action="append",
        default=None,
        metavar="V | FIELD=V",
        help="select the sweep's grid point by its value (FIELD=V, repeated, for a grid of several fields)",
    )
    parser.add_argument(
        "--all-points",
        action="store_true",
        help="every point and seed of a sweep, deterministic, --episodes first episodes each, one program",
    )
    parser.add_argument("--stochastic", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--step",
        type=int,
        default=None,
        help="the checkpoint to load, by its update count (default: the newest intact one)",
    )
    parser.add_argument("--video", default=None, metavar="MP4")
    args = parse_args(parser, argv)
    for flag, value in (("--steps", args.steps), ("--episodes", args.episodes)):
        if value < 1:
            parser.error(f"{flag} = {value} is invalid; allowed: an integer >= 1")
    if args.video:
        check_writable(args.video)
    from ppo_mjx import checkpoint, runner

    env_name = runner.RunDir(args.run_dir).config()["env"]
    steps = runner.RunDir(args.run_dir).checkpoint_steps()
    if args.step is not None and args.step not in steps:
        raise checkpoint.CheckpointError(
            f"--step {args.step}: {args.run_dir!r} has no checkpoint at update {args.step}; allowed: {steps}"
        )
    config_over, env_over = split_overrides(args.set, env_name)
    if config_over:
        parser.error(
            f"--set {sorted(config_over)}: config fields are the training run's; evaluation pins env options only"
        )
    if args.all_points:
        if args.index is not None or args.value or args.video or args.stochastic:
            parser.error(
                "--all-points evaluates every point deterministically; drop --index, --value, --video, --stochastic"
            )
        print(points_table(evaluate_points(args.run_dir, args.episodes, env_over, args.seed, args.step)))
        return
    policy = load_policy(
        args.run_dir, index=args.index, value=_grid_value(args.value), env_overrides=env_over, step=args.step
    )
    finite = all(bool(np.isfinite(np.asarray(x)).all()) for x in jax.tree.leaves(policy.params))
    if not finite:
        print(
            "[ppo_mjx] this policy diverged: its parameters are not finite (the run's loss went non-finite); "
            "its return and success below mean nothing"
        )
    report = evaluate(policy, args.steps, args.episodes, not args.stochastic, args.seed, args.video)
    print(format_table(report) + ("" if finite else "\n(diverged)"))
    if args.video:
        print(f"video: {args.video}")


def _grid_value(texts: list[str] | None):
    """--value texts -> a value ("0.99") or {field: value} ("gamma=0.99", repeated)."""
    if not texts:
        return None
    if len(texts) == 1 and "=" not in texts[0]:
        return parse_value(texts[0])
    pairs = [t.split("=", 1) for t in texts]
    if any(len(p) != 2 for p in pairs):
        raise SystemExit(f"error: --value: give one value, or FIELD=V for each field; got {texts}")
    return {k: parse_value(v) for k, v in pairs}
