#!/usr/bin/env python3
"""Two variants of the same ramps, paired sample by sample: Phi and z at every P*, the paired differences
against the samples' own scatter, and what each variant cost (simulated time and steps).

Usage: paired-ramps.py OUT_STEM --ref RUN... --var RUN... [--labels REF VAR] [--split P]

Each RUN is a sample's run directory (its `states.csv`); the i-th --ref run is paired with the i-th --var
run, which should start from the same aggregate (`cohpack run --from-aggregate`). Writes OUT_STEM.csv (one
row per P* index: the P*, both means, the mean paired difference and its standard error, the spread of the
reference samples, and the simulated time of both), OUT_STEM-curves.csv (the means in long form, one row
per variant and state, for `cohpack plot --series variant`), and prints a markdown summary. Where the
ramps part onto other branches, a state's difference is of either sign from sample to sample; the summary
also gives, per sample, the mean difference over the states below and above P* = `--split` (default 1),
and the mean of those over the samples with its standard error: one number per range that the branching
cannot fake.
Only the standard library is used.
"""
import argparse
import csv
import math
import os
import statistics
import sys


def states(run):
    path = os.path.join(run, "states.csv")
    try:
        with open(path) as f:
            return list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"paired-ramps.py: cannot read {path}: {e.strerror}")


def mean_err(xs):
    if not xs:
        return float("nan"), float("nan")
    m = statistics.mean(xs)
    return m, (statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else float("nan"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_stem")
    ap.add_argument("--ref", nargs="+", required=True)
    ap.add_argument("--var", nargs="+", required=True)
    ap.add_argument("--labels", nargs=2, default=["ref", "var"])
    ap.add_argument("--split", type=float, default=1.0)
    a = ap.parse_args()
    if len(a.ref) != len(a.var):
        sys.exit(f"paired-ramps.py: {len(a.ref)} --ref runs but {len(a.var)} --var runs; they pair in order")
    pairs = [(states(r), states(v)) for r, v in zip(a.ref, a.var)]
    depth = min(min(len(r), len(v)) for r, v in pairs)
    if depth == 0:
        sys.exit("paired-ramps.py: a run has no state yet")
    ref_label, var_label = a.labels
    rows = []
    for i in range(depth):
        ps = {round(float(r[i]["p_star"]), 6) for r, v in pairs} | {round(float(v[i]["p_star"]), 6) for r, v in pairs}
        if len(ps) != 1:
            sys.exit(f"paired-ramps.py: state {i} is at different P* in different runs: {sorted(ps)}")
        phi_r = [float(r[i]["solid_fraction"]) for r, v in pairs]
        phi_v = [float(v[i]["solid_fraction"]) for r, v in pairs]
        z_r = [float(r[i]["z"]) for r, v in pairs]
        z_v = [float(v[i]["z"]) for r, v in pairs]
        dphi, dphi_err = mean_err([y - x for x, y in zip(phi_r, phi_v)])
        dz, dz_err = mean_err([y - x for x, y in zip(z_r, z_v)])
        rows.append({
            "index": i,
            "p_star": ps.pop(),
            f"phi_{ref_label}": statistics.mean(phi_r),
            f"phi_{var_label}": statistics.mean(phi_v),
            "dphi": dphi,
            "dphi_err": dphi_err,
            "phi_spread": statistics.stdev(phi_r) if len(phi_r) > 1 else float("nan"),
            "z_spread": statistics.stdev(z_r) if len(z_r) > 1 else float("nan"),
            f"z_{ref_label}": statistics.mean(z_r),
            f"z_{var_label}": statistics.mean(z_v),
            "dz": dz,
            "dz_err": dz_err,
            f"time_{ref_label}": statistics.mean(float(r[i]["sim_time"]) for r, v in pairs),
            f"time_{var_label}": statistics.mean(float(v[i]["sim_time"]) for r, v in pairs),
            "equilibrium": all(r[i]["equilibrium"] == "true" and v[i]["equilibrium"] == "true" for r, v in pairs),
        })
    with open(a.out_stem + ".csv.tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{x:.6g}" if isinstance(x, float) else x) for k, x in row.items()})
    os.replace(a.out_stem + ".csv.tmp", a.out_stem + ".csv")
    # The same means in long form, one row per variant and state, for `cohpack plot --series variant`.
    with open(a.out_stem + "-curves.csv.tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "p_star", "solid_fraction", "z", "sim_time"])
        for label in (ref_label, var_label):
            for row in rows:
                w.writerow([label, f"{row['p_star']:.6g}", f"{row[f'phi_{label}']:.6g}",
                            f"{row[f'z_{label}']:.6g}", f"{row[f'time_{label}']:.6g}"])
    os.replace(a.out_stem + "-curves.csv.tmp", a.out_stem + "-curves.csv")

    print(f"{len(pairs)} pairs, {depth} states each ({var_label} against {ref_label}; wrote {a.out_stem}.csv and {a.out_stem}-curves.csv)\n")
    print(f"| P* | Phi {ref_label} | dPhi | spread of Phi | z {ref_label} | dz | spread of z | T0 {ref_label} | T0 {var_label} |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['p_star']:.4g} | {row[f'phi_{ref_label}']:.4f} | {row['dphi']:+.4f} ± {row['dphi_err']:.4f} "
              f"| {row['phi_spread']:.4f} | {row[f'z_{ref_label}']:.3f} | {row['dz']:+.3f} ± {row['dz_err']:.3f} | {row['z_spread']:.3f} "
              f"| {row[f'time_{ref_label}']:.0f} | {row[f'time_{var_label}']:.0f} |")
    # A state moved when its paired difference is both resolved (beyond two paired errors) and larger
    # than the standard error of the reference ensemble's mean (spread / sqrt(n)): the scatter of the
    # mean that the ensemble reports.
    n = len(pairs)
    for q, name in (("phi", "Phi"), ("z", "z")):
        d, err, spread = f"d{q}", f"d{q}_err", f"{q}_spread"
        moved = [r for r in rows if abs(r[d]) > 2 * r[err] and abs(r[d]) > r[spread] / math.sqrt(n)]
        print(f"\nstates whose mean {name} moved (beyond two paired errors and the reference mean's standard error): "
              f"{len(moved)} of {depth}"
              + (" (" + ", ".join(f"P* {r['p_star']:.4g}: {r[d]:+.4f} ± {r[err]:.4f}, s.e. {r[spread] / math.sqrt(n):.4f}" for r in moved) + ")" if moved else ""))
        worst = max(rows, key=lambda r: abs(r[d]) / r[spread] if r[spread] > 0 else 0)
        print(f"largest |d{name}| against the spread of the reference samples: {abs(worst[d]) / worst[spread]:.2f} at P* {worst['p_star']:.4g}")
    for q, column, digits in (("Phi", "solid_fraction", 4), ("z", "z", 3)):
        for name, inside in ((f"P* < {a.split:g}", lambda p: p < a.split), (f"P* >= {a.split:g}", lambda p: p >= a.split)):
            per_sample = [statistics.mean(float(v[i][column]) - float(r[i][column])
                                          for i in range(depth) if inside(float(r[i]["p_star"])))
                          for r, v in pairs if any(inside(float(r[i]["p_star"])) for i in range(depth))]
            if per_sample:
                m, e = mean_err(per_sample)
                print(f"mean d{q} over {name}, per sample: {m:+.{digits}f} ± {e:.{digits}f} "
                      f"({', '.join(f'{x:+.{digits}f}' for x in per_sample)})")
    t_ref = sum(r[f"time_{ref_label}"] for r in rows)
    t_var = sum(r[f"time_{var_label}"] for r in rows)
    print(f"simulated time per sample over these states: {t_ref:.0f} T0 ({ref_label}), {t_var:.0f} T0 ({var_label}), ratio {t_ref / t_var:.2f}")
    print("every state in equilibrium in both" if all(r["equilibrium"] for r in rows) else "NOT every state in equilibrium")


if __name__ == "__main__":
    main()
