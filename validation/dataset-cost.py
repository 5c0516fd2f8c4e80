#!/usr/bin/env python3
"""The measured cost of a Fig. 3 data set from its own records, finished or not.

Usage: validation/dataset-cost.py WORK_DIR [--pauses FILE]

WORK_DIR is the directory of `validation/fig3-dataset.sh`. Every sample directory under it (a part
`paper-SETTING-N` of one sample, or its `sample-K`) has a `checkpoint.json`: the aggregation's wall time
(summed over every resume) and one row per finished state with its wall time. This prints, per sample, the
wall seconds of the aggregation, of the states and their sum, where it stands (aggregating, or how many
states are done: the ramp of `configs/paper-fig3-*.toml` has 26), then the totals per
part and in all, and the longest sample (the critical path when every sample has a core of its own).
Wall seconds are core-seconds for the data set's one-thread jobs on a machine whose cores are not shared.

`--pauses FILE` subtracts the intervals a job was stopped (lines `stop PID UNIX_TIME` and
`cont PID UNIX_TIME`, as written by whoever paused it) from the total: they cannot be put on a sample,
so they are reported apart.
"""

import json
import sys
from pathlib import Path


def sample_dirs(work: Path):
    for checkpoint in sorted(work.glob("paper-*/**/checkpoint.json")):
        yield checkpoint.parent


def paused_seconds(path: Path) -> float:
    stopped, total = {}, 0.0
    for line in path.read_text().splitlines():
        fields = line.split()
        if len(fields) != 3:
            continue
        what, pid, t = fields[0], fields[1], float(fields[2])
        if what == "stop":
            stopped[pid] = t
        elif what == "cont" and pid in stopped:
            total += t - stopped.pop(pid)
    return total


def main(argv):
    if len(argv) not in (2, 4) or (len(argv) == 4 and argv[2] != "--pauses"):
        sys.exit(__doc__)
    work = Path(argv[1])
    if not work.is_dir():
        sys.exit(f"{work}: not a directory (expected the WORK_DIR of fig3-dataset.sh)")
    rows, parts = [], {}
    for d in sample_dirs(work):
        try:
            c = json.loads((d / "checkpoint.json").read_text())
        except (OSError, ValueError) as e:
            sys.exit(f"{d / 'checkpoint.json'}: cannot be read ({e})")
        aggregation = float(c.get("aggregation_wall_s", 0.0))
        states = sum(float(r["wall_s"]) for r in c.get("rows", []))
        phase = c.get("phase", {})
        if phase.get("phase") == "states":
            done = f"{phase.get('done', 0)} states done"
        else:
            done = str(phase.get("phase", "?"))
        name = str(d.relative_to(work))
        part = name.split("/")[0]
        rows.append((name, aggregation, states, len(c.get("rows", [])), done))
        parts[part] = parts.get(part, 0.0) + aggregation + states
    if not rows:
        sys.exit(f"{work}: no sample has a checkpoint yet")
    print("| sample | aggregation, s | states, s (count) | total, s | where |")
    print("|---|---|---|---|---|")
    for name, a, s, k, done in rows:
        print(f"| {name} | {a:.0f} | {s:.0f} ({k}) | {a + s:.0f} | {done} |")
    total = sum(parts.values())
    print()
    for part, seconds in sorted(parts.items()):
        print(f"{part}: {seconds / 3600:.2f} h")
    longest = max(rows, key=lambda r: r[1] + r[2])
    print(f"all samples so far: {total / 3600:.2f} core-hours")
    if len(argv) == 4:
        paused = paused_seconds(Path(argv[3]))
        print(f"of which paused (from {argv[3]}): {paused / 3600:.2f} h; "
              f"without: {(total - paused) / 3600:.2f} core-hours")
    print(f"longest sample so far: {longest[0]}, {(longest[1] + longest[2]) / 3600:.2f} h")


if __name__ == "__main__":
    main(sys.argv)
