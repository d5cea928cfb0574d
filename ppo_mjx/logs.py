"""Run outputs: metrics CSV, TensorBoard scalars, and learning-curve plots."""

from __future__ import annotations

import csv
import os
from typing import Iterable, Mapping, Sequence

import numpy as np

INDEX_COLUMNS = ("point", "seed", "update")


def nanmean(x, axis=None):
    """np.nanmean without the all-NaN warning (NaN until an episode has finished)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        return np.nanmean(x, axis=axis)


def nanstd(x, axis=None):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        return np.nanstd(x, axis=axis)


def write_rows(path: str, rows: Sequence[Mapping], append: bool = True) -> None:
    """Append rows to a CSV (header from the first row when the file is new). Rows with
    columns the file lacks (a run resumed by newer code) rewrite it with the union of
    columns, old rows blank there, instead of misaligning the appended values."""
    if not rows:
        return
    new = not (append and os.path.exists(path) and os.path.getsize(path) > 0)
    fields = list(rows[0].keys())
    if not new:
        with open(path, newline="") as f:
            header = next(csv.reader(f), [])
        if set(fields) - set(header):
            old = read_rows(path)
            union = header + [k for k in fields if k not in header]
            tmp = path + ".tmp"
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=union, restval="")
                w.writeheader()
                w.writerows(old)
                w.writerows(rows)
            os.replace(tmp, path)
            return
        fields = header
    with open(path, "w" if new else "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, restval="")
        if new:
            w.writeheader()
        w.writerows(rows)


def read_rows(path: str) -> list[dict]:
    """The rows of a metrics CSV. A last line without its newline, cut by a kill in the middle
    of an append, is dropped (its run resumes from a checkpoint before it anyway)."""
    with open(path, newline="") as f:
        lines = f.read().splitlines(keepends=True)
    if lines and not lines[-1].endswith(("\n", "\r")):
        lines = lines[:-1]
    rows = csv.DictReader(lines)
    return [{k: _num(v) for k, v in r.items()} for r in rows if None not in r and None not in r.values()]


def missing_updates(rows: list[dict], max_update: int) -> list[str]:
    """Where the rows of each (point, seed) miss updates 1..max_update: ["point 0 seed 1: updates
    20-39", ...] (empty when complete)."""
    have: dict[tuple, set] = {}
    for r in rows:
        have.setdefault((r["point"], r["seed"]), set()).add(int(r["update"]))
    gaps = []
    for (point, seed), updates in sorted(have.items()):
        missing = sorted(set(range(1, max_update + 1)) - updates)
        runs = []  # contiguous ranges
        for u in missing:
            if runs and u == runs[-1][1] + 1:
                runs[-1][1] = u
            else:
                runs.append([u, u])
        gaps += [f"point {point} seed {seed}: updates {a}" + (f"-{b}" if b > a else "") for a, b in runs]
    return gaps


def truncate_rows(path: str, max_update: int) -> None:
    """Keep only rows with update <= max_update (atomic rewrite), e.g. before a resume; a file
    missing rows of those updates (cut or edited) is refused, naming them, and left as it is."""
    if not os.path.exists(path):
        return
    rows = [r for r in read_rows(path) if r["update"] <= max_update]
    gaps = missing_updates(rows, max_update)
    if gaps:
        raise ValueError(
            f"{path} is missing rows the checkpoint at update {max_update} has trained ({'; '.join(gaps[:6])}"
            f"{'; ...' if len(gaps) > 6 else ''}); a resume would report them as diverged. Restore the "
            "file, or start the run again in a new --out"
        )
    tmp = path + ".tmp"
    if os.path.exists(tmp):
        os.remove(tmp)
    write_rows(tmp, rows, append=False)
    if not rows:
        open(tmp, "w").close()
    os.replace(tmp, path)


def _num(v: str):
    if v == "":  # a column this row predates
        return float("nan")
    try:
        f = float(v)
        return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f
    except ValueError:
        return v


def curves(rows: Iterable[Mapping], metric: str, num_points: int, num_seeds: int):
    """rows -> (env_steps [U], values [P, S, U]) for one metric (NaN where missing)."""
    rows = list(rows)
    updates = sorted({int(r["update"]) for r in rows})
    pos = {u: i for i, u in enumerate(updates)}
    vals = np.full((num_points, num_seeds, len(updates)), np.nan)
    steps = np.zeros(len(updates))
    for r in rows:
        i = pos[int(r["update"])]
        vals[int(r["point"]), int(r["seed"]), i] = float(r.get(metric, np.nan))
        steps[i] = float(r["env_steps"])
    return steps, vals


def plot_curves(rows, path: str, labels: Sequence[str], num_seeds: int, metrics: Sequence[str], title: str = ""):
    """One panel per metric; one line per grid point with mean +- std over seeds. Saves the
    figure to `path` and returns it (no pyplot state is touched, so notebooks keep their backend)."""
    from matplotlib.figure import Figure

    rows = list(rows)
    metrics = [m for m in metrics if rows and m in rows[0]]
    fig = Figure(figsize=(5.5 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        steps, vals = curves(rows, metric, len(labels), num_seeds)
        for p, label in enumerate(labels):
            mean, std = nanmean(vals[p], 0), nanstd(vals[p], 0)
            ax.plot(steps, mean, label=label)
            if num_seeds > 1:
                ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("env steps")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    if len(labels) > 1 or labels[0]:
        axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


class TensorBoard:
    """One SummaryWriter per grid point under `root/<label>`; scalars are means over seeds."""

    def __init__(self, root: str, labels: Sequence[str]):
        from tensorboardX import SummaryWriter

        self.writers = [SummaryWriter(os.path.join(root, label or "run")) for label in labels]

    def write(self, point: int, step: int, scalars: Mapping[str, float]) -> None:
        for k, v in scalars.items():
            if np.isfinite(v):
                self.writers[point].add_scalar(k, float(v), step)

    def flush(self) -> None:
        for w in self.writers:
            w.flush()

    def close(self) -> None:
        for w in self.writers:
            w.close()


def _records(data: bytes):
    """(step, raw record bytes) of each TFRecord-framed event in `data` (a partial last one is left out)."""
    import struct as _struct

    from tensorboardX.proto import event_pb2

    pos = 0
    while pos + 12 <= len(data):
        (length,) = _struct.unpack("<Q", data[pos : pos + 8])
        end = pos + 12 + length + 4
        if end > len(data):
            return
        yield int(event_pb2.Event.FromString(data[pos + 12 : pos + 12 + length]).step), data[pos:end]
        pos = end


def truncate_events(root: str, max_step: int) -> None:
    """Drop the TensorBoard events past `max_step` (env steps) from every event file under
    `root`, as a resume truncates metrics.csv to its checkpoint, so the resumed run's events
    neither repeat nor skip steps. Kept records are copied byte for byte (CRCs included)."""
    for folder, _, files in os.walk(root):
        for name in files:
            if "tfevents" not in name:
                continue
            path = os.path.join(folder, name)
            with open(path, "rb") as f:
                data = f.read()
            kept = b"".join(raw for step, raw in _records(data) if step <= max_step)
            if kept != data:
                with open(path + ".tmp", "wb") as f:
                    f.write(kept)
                os.replace(path + ".tmp", path)


def read_scalars(run_dir: str) -> dict[str, list[tuple[int, float]]]:
    """Scalars of every TensorBoard event file under `run_dir`: {tag: [(step, value), ...]}.
    Reads the TFRecord framing directly, so TensorBoard itself need not be installed."""
    from tensorboardX.proto import event_pb2

    out: dict[str, list[tuple[int, float]]] = {}
    for root, _, files in os.walk(run_dir):
        for name in sorted(f for f in files if "tfevents" in f):
            with open(os.path.join(root, name), "rb") as f:
                data = f.read()
            for _, raw in _records(data):
                event = event_pb2.Event.FromString(raw[12:-4])
                for v in event.summary.value:
                    out.setdefault(v.tag, []).append((int(event.step), float(v.simple_value)))
    return out
