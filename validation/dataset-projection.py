#!/usr/bin/env python3
"""The Fig. 3 data set's cost projected from the T0 of its N = 1400 ramps, for a protocol not run at full size.

Usage: validation/dataset-projection.py --ramp rr=T0 --ramp norr=T0 [--largest-cluster-fraction]
                                        [--aggregation-step F] [--speedup T=S ...] [--cores C,C,...]

A ramp (assembly and the 26 states) takes about as many T0 at N = 10976 as at N = 1400 (validation/cost.md,
"The data set timed: in part"), so the mean T0 a ramp of a protocol's five N = 1400 samples (`--ramp`,
e.g. the sum of `sim_time` in each sample's states.csv, averaged) gives the ramp of every sample. Each
sample's one-thread time is then its aggregation plus T0 x steps a T0 x time a disk-step x N, with the
inputs below, measured on the machine the data set ran on (cost.md): the data set's parts are those of
configs/paper-fig3-*.toml (5 x 1400, 4 x 5600, 1 x 10976 per setting). `--largest-cluster-fraction`
ends each aggregation at 99 % of the disks in one cluster (`aggregation.largest_cluster_fraction =
0.99`), charged at the fraction of the N = 10976 aggregation's T0 it saved there. `--aggregation-step F`
charges each aggregation at `aggregation.time_step_factor = F` instead of the dynamics' 0.2: its steps
times 0.2 / F, the T0 to one cluster taken as unchanged (as measured on the N = 1400 pairs,
validation/aggregation.md). Prints the core-hours,
the lower bound core-hours / 16 on 16 cores, and the critical path (the longest sample) on one thread, at
each `--speedup T=S` (default 2=1.7, threads.md) and on four perfect threads (N = 10976 has four blocks),
and for each `--cores C` (default 2,16,64) the lower bound of the wall time on C cores: the larger of
core-hours / C and the critical path on the threads C leaves it (at most its blocks), at the measured
speed-up for that thread count or, where none is given, perfect scaling: `dataset-cost.py`'s bounds.
A projection, not a timing: the inputs marked "assumed" were not measured.
"""

import argparse
import importlib.util
import sys
from pathlib import Path

# The data set's own accounting (blocks per sample, speed-up bounds, the flags' parsing), shared.
_spec = importlib.util.spec_from_file_location("dataset_cost", Path(__file__).with_name("dataset-cost.py"))
cost = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cost)

STEPS_PER_T0 = 7746  # the dynamic ramp's time step at the papers' law (states.csv: steps / sim_time)
PARTS = [(1400, 5), (5600, 4), (10976, 1)]
# Seconds a disk-step of a ramp, one thread, two jobs on two cores.
DISK_STEP = {
    ("rr", 1400): 20e-9, ("norr", 1400): 20e-9,  # the N = 1400 ramps of settle-window.md
    ("rr", 5600): 30e-9, ("norr", 5600): 30e-9,  # assumed, between N = 1400 and 10976
    ("rr", 10976): 1 / (2700 * 10976), ("norr", 10976): 1 / (2200 * 10976),  # the data set's states
}
# One-thread seconds of an aggregation to one cluster.
AGGREGATION = {
    ("rr", 1400): 120, ("norr", 1400): 450,  # measured 110-130 and 110-990 s (cost.md, 2026-12-24)
    ("rr", 5600): 1150,  # measured, one sample
    ("rr", 10976): 3483,  # the data set's run of 2026-12-24/25 (busy machine)
    ("norr", 10976): 6080,  # the data set's run of e589c36, 2026-12-25 (two jobs on two cores)
}
# assumed: the rr time times the norr / rr ratio at N = 10976
AGGREGATION[("norr", 5600)] = AGGREGATION[("rr", 5600)] * AGGREGATION[("norr", 10976)] / AGGREGATION[("rr", 10976)]
# The time step factor the aggregations above ran at (the dynamics' default).
AGGREGATION_STEP = 0.2
# T0 to 99 % of the disks in one cluster over T0 to one cluster, the N = 10976 samples.
TO_99_PERCENT = {"rr": 650 / 1338, "norr": 1050 / 2369}


def pairs(values, what):
    out = {}
    for value in values:
        key, sep, number = value.partition("=")
        try:
            out[key] = float(number)
        except ValueError:
            sep = ""
        if not sep:
            sys.exit(f"dataset-projection.py: {what}: expected KEY=NUMBER, got `{value}`")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ramp", action="append", required=True, help="SETTING=T0 (rr and norr)")
    ap.add_argument("--largest-cluster-fraction", action="store_true")
    ap.add_argument("--aggregation-step", type=float, default=AGGREGATION_STEP,
                    help=f"aggregation.time_step_factor (default {AGGREGATION_STEP}, the dynamics')")
    ap.add_argument("--speedup", action="append", default=[], help="THREADS=SPEEDUP")
    ap.add_argument("--cores", default="2,16,64", help="C,C,... (default 2,16,64)")
    a = ap.parse_args()
    if not a.aggregation_step > 0:
        sys.exit(f"dataset-projection.py: --aggregation-step: expected a number > 0, got {a.aggregation_step}")
    cores = cost.parse_cores(a.cores)
    ramp = pairs(a.ramp, "--ramp")
    if sorted(ramp) != ["norr", "rr"]:
        sys.exit(f"dataset-projection.py: --ramp: expected rr=T0 and norr=T0, got {sorted(ramp)}")
    speedups = cost.parse_speedups(a.speedup or ["2=1.7"])
    samples = []
    for setting in ("rr", "norr"):
        for n, count in PARTS:
            aggregation = AGGREGATION[(setting, n)] * (TO_99_PERCENT[setting] if a.largest_cluster_fraction else 1)
            aggregation *= AGGREGATION_STEP / a.aggregation_step
            seconds = aggregation + ramp[setting] * STEPS_PER_T0 * DISK_STEP[(setting, n)] * n
            print(f"{setting} N = {n}: {seconds / 3600:.2f} h a sample ({aggregation / 3600:.2f} h aggregation), x {count}")
            samples += [(seconds, setting, n)] * count
    core_hours = sum(s for s, _, _ in samples) / 3600
    longest, setting, n = max(samples)
    print(f"core-hours: {core_hours:.1f}; on 16 cores at least {core_hours / 16:.2f} h")
    on_threads = ", ".join(f"{longest / 3600 / s:.2f} h on {t} threads" for t, s in sorted(speedups.items()))
    most = cost.blocks(n)
    print(f"critical path: {setting} N = {n}, {longest / 3600:.2f} h on one thread, {on_threads}, "
          f"{longest / 3600 / most:.2f} h on {most} perfect threads")
    for c in cores:
        # The lower bound: the critical path at the best speed-up its threads may give.
        _, fastest = cost.speedup_bounds(min(most, c), speedups)
        path = longest / fastest
        print(f"{c} cores: at least {max(core_hours / c, path / 3600):.2f} h "
              f"(core-hours / {c}: {core_hours / c:.2f} h, critical path: {path / 3600:.2f} h)")


if __name__ == "__main__":
    main()
