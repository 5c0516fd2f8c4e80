#!/usr/bin/env python3
"""The measured cost of a Fig. 3 data set from its own records, finished or not, and its wall time on C cores.

Usage: validation/dataset-cost.py WORK_DIR [--pauses FILE] [--cores C,C,...] [--speedup T=S ...] [--states K]

WORK_DIR is the directory of `validation/fig3-dataset.sh`. Every sample directory under it (a part
`paper-SETTING-N` of one sample, or its `sample-K`) has a `checkpoint.json`: the aggregation's wall time
(summed over every resume) and one row per finished state with its wall time. This prints, per sample, the
wall seconds of the aggregation, of the states and their sum, where it stands (aggregating, or how many
states are done: the ramp of `configs/paper-fig3-*.toml` has 26, `--states K` for another), then the totals per part and in all, and
the longest sample (the critical path when every sample has a core of its own). Wall seconds are
core-seconds for the data set's one-thread jobs on a machine whose cores are not shared.

`--pauses FILE` subtracts the intervals a job was stopped (lines `stop PID UNIX_TIME [SAMPLE]` and
`cont PID UNIX_TIME [SAMPLE]`, as written by whoever paused it; SAMPLE is the sample's directory under
WORK_DIR): from its sample when the line names it, from the total only when it does not.

`--cores 2,16,64` gives, for each core count C, the wall time of the samples measured so far (of the whole
data set once every sample is done):
- one thread a sample, longest first, each on the first free core (the schedule `fig3-dataset.sh` runs):
  an achievable wall time;
- the lower bound max(core-seconds / C, critical path), where the critical path is the longest sample on
  the threads it can use: at most its blocks (`Partition::of` in src/model/forces.rs: one below 4096
  disks, then the largest power of two with 2048 disks a block, at most 16) and at most C. Its speed-up on
  T threads is what `--speedup T=S` says (measured values, e.g. `--speedup 2=1.7` from
  validation/threads.md); a thread count with no measured value is given two bounds: the speed-up of the
  largest measured count below it (no gain from more threads) and T itself (perfect scaling).
"""

import argparse
import json
import sys
from pathlib import Path

BLOCK_DISKS = 2048
MAX_BLOCKS = 16


def sample_dirs(work: Path):
    for checkpoint in sorted(work.glob("paper-*/**/checkpoint.json")):
        yield checkpoint.parent


def paused_seconds(path: Path):
    """(seconds per named sample, seconds not named)."""
    stopped, per_sample, unnamed = {}, {}, 0.0
    for number, line in enumerate(path.read_text().splitlines(), 1):
        fields = line.split()
        if len(fields) not in (3, 4) or fields[0] not in ("stop", "cont"):
            sys.exit(f"{path}:{number}: expected `stop|cont PID UNIX_TIME [SAMPLE]`, got `{line}`")
        what, pid, t = fields[0], fields[1], float(fields[2])
        sample = fields[3] if len(fields) == 4 else None
        if what == "stop":
            stopped[pid] = t
        elif pid in stopped:
            seconds = t - stopped.pop(pid)
            if sample is None:
                unnamed += seconds
            else:
                per_sample[sample] = per_sample.get(sample, 0.0) + seconds
    return per_sample, unnamed


def blocks(n: int) -> int:
    """The number of blocks of an N-disk sample, as `Partition::of`."""
    most = min(max(n // BLOCK_DISKS, 1), MAX_BLOCKS)
    power = 1
    while power * 2 <= most:
        power *= 2
    return power


def disks_of(name: str) -> int:
    """N from a part's name `paper-SETTING-N`."""
    try:
        return int(name.split("/")[0].rsplit("-", 1)[1])
    except (IndexError, ValueError):
        sys.exit(f"{name}: expected a part directory named paper-SETTING-N")


def longest_first(costs, cores: int) -> float:
    """Wall time of one-thread jobs, longest first, each on the first free core."""
    free = [0.0] * cores
    for c in sorted(costs, reverse=True):
        k = free.index(min(free))
        free[k] += c
    return max(free)


def speedup_bounds(threads: int, measured: dict) -> tuple:
    """(low, high) speed-up on `threads` threads from the measured ones (1 thread: 1)."""
    known = {1: 1.0, **measured}
    if threads in known:
        return known[threads], known[threads]
    below = max(t for t in known if t < threads)
    return known[below], float(threads)


def parse_cores(text: str) -> list:
    """Core counts from `2,16,64` (empty: none)."""
    try:
        cores = [int(c) for c in text.split(",") if c]
        if any(c < 1 for c in cores):
            raise ValueError
    except ValueError:
        sys.exit(f"--cores: expected core counts like 2,16,64, got `{text}`")
    return cores


def parse_speedups(items) -> dict:
    """{threads: speed-up} from `--speedup T=S` values."""
    measured = {}
    for item in items:
        try:
            t, s = item.split("=")
            measured[int(t)] = float(s)
        except ValueError:
            sys.exit(f"--speedup: expected THREADS=SPEEDUP like 2=1.7, got `{item}`")
    return measured


def hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h"


def main():
    parser = argparse.ArgumentParser(usage=__doc__.split("\n\n")[1].removeprefix("Usage: "))
    parser.add_argument("work", type=Path)
    parser.add_argument("--pauses", type=Path)
    parser.add_argument("--cores", default="")
    parser.add_argument("--speedup", action="append", default=[])
    parser.add_argument("--states", type=int, default=26)
    args = parser.parse_args()
    work = args.work
    if not work.is_dir():
        sys.exit(f"{work}: not a directory (expected the WORK_DIR of fig3-dataset.sh)")
    cores = parse_cores(args.cores)
    measured = parse_speedups(args.speedup)
    per_sample, unnamed = ({}, 0.0) if args.pauses is None else paused_seconds(args.pauses)

    rows, parts = [], {}
    for d in sample_dirs(work):
        try:
            c = json.loads((d / "checkpoint.json").read_text())
        except (OSError, ValueError) as e:
            sys.exit(f"{d / 'checkpoint.json'}: cannot be read ({e})")
        name = str(d.relative_to(work))
        aggregation = float(c.get("aggregation_wall_s", 0.0))
        states = sum(float(r["wall_s"]) for r in c.get("rows", []))
        paused = per_sample.get(name, 0.0)
        phase = c.get("phase", {})
        if phase.get("phase") == "states":
            done = f"{phase.get('done', 0)} states done"
        else:
            done = str(phase.get("phase", "?"))
        finished = phase.get("phase") == "states" and phase.get("done", 0) >= args.states
        cost = aggregation + states - paused
        part = name.split("/")[0]
        rows.append((name, aggregation, states, len(c.get("rows", [])), paused, cost, done, finished))
        parts[part] = parts.get(part, 0.0) + cost
    if not rows:
        sys.exit(f"{work}: no sample has a checkpoint yet")
    print("| sample | aggregation, s | states, s (count) | paused, s | cost, s | where |")
    print("|---|---|---|---|---|---|")
    for name, a, s, k, p, cost, done, _ in rows:
        print(f"| {name} | {a:.0f} | {s:.0f} ({k}) | {p:.0f} | {cost:.0f} | {done} |")
    total = sum(parts.values())
    print()
    for part, seconds in sorted(parts.items()):
        print(f"{part}: {hours(seconds)}")
    print(f"all samples so far: {total / 3600:.2f} core-hours (pauses named per sample taken off)")
    if unnamed:
        print(f"paused, not named per sample: {hours(unnamed)}; without: {(total - unnamed) / 3600:.2f} core-hours")
        total -= unnamed
    longest = max(rows, key=lambda r: r[5])
    print(f"longest sample so far: {longest[0]}, {hours(longest[5])}")
    if not cores:
        return
    unfinished = sum(1 for r in rows if not r[7])
    print()
    if unfinished:
        print(f"{unfinished} of {len(rows)} samples not finished: the wall times below are of the work "
              "measured so far, not of the data set")
    print("| cores | one thread a sample, longest first | core-hours / cores | critical path | lower bound |")
    print("|---|---|---|---|---|")
    costs = [r[5] for r in rows]
    for c in cores:
        schedule = longest_first(costs, c)
        fill = total / c
        # The critical path: the sample with the longest time on the threads it can use.
        paths = []
        for name, *_, cost, _, _ in rows:
            threads = min(blocks(disks_of(name)), c)
            low, high = speedup_bounds(threads, measured)
            paths.append((cost / low, cost / high, name, threads))
        slow, fast, name, threads = max(paths)
        path = hours(slow) if slow == fast else f"{hours(fast)}-{hours(slow)}"
        bound = max(fill, fast), max(fill, slow)
        bound_text = hours(bound[0]) if bound[0] == bound[1] else f"{hours(bound[0])}-{hours(bound[1])}"
        print(f"| {c} | {hours(schedule)} | {hours(fill)} | {path} ({name}, {threads} threads) | {bound_text} |")


if __name__ == "__main__":
    main()
