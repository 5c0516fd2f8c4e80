#!/usr/bin/env python3
"""The barostat study's tables: one row per (setting, variant, sample) in barostat.csv and, per rolling
setting, the ensemble means with paired differences in barostat-tables.md.

Usage: barostat_table.py STUDY_DIR OUT_STEM REFERENCE_VARIANT

STUDY_DIR holds base/{norr,rr}/sample-K (the aggregations, assembled with the former barostat) and
map/{norr,rr}-VARIANT/sample-K (each variant's assembly from the same aggregate), as
validation/barostat-study.sh lays them out. Only the standard library is used.
"""
import csv
import glob
import math
import os
import re
import sys


def first_state(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return rows[0] if rows else None


def number(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def collect(study):
    rows = []
    dirs = sorted(glob.glob(os.path.join(study, "base", "*", "sample-*")))
    dirs += sorted(glob.glob(os.path.join(study, "map", "*", "sample-*")))
    for d in dirs:
        f = os.path.join(d, "states.csv")
        if not os.path.exists(f):
            continue
        r = first_state(f)
        if r is None:
            continue
        parent = os.path.basename(os.path.dirname(d))
        if os.path.basename(os.path.dirname(os.path.dirname(d))) == "base":
            setting, variant = parent, "former"
        else:
            setting, variant = parent.split("-", 1)
        rows.append(
            {
                "setting": setting,
                "variant": variant,
                "sample": int(d.rsplit("-", 1)[1]),
                "solid_fraction": number(r["solid_fraction"]),
                "z": number(r["z"]),
                "max_strain_rate": number(r.get("max_strain_rate")),
                "mean_strain_rate": number(r.get("mean_strain_rate")),
                "sliding_fraction": number(r.get("sliding_fraction")),
                "rolling_fraction": number(r.get("rolling_fraction")),
                "stability": r["stability"],
                "equilibrium": r["equilibrium"],
                "residual": number(r["max_force_residual"]) / number(r["force_scale"]),
                "sim_time": number(r["sim_time"]),
                "wall_s": number(r["wall_s"]),
            }
        )
    return rows


def mean_err(xs):
    xs = [x for x in xs if not math.isnan(x)]
    if not xs:
        return float("nan"), float("nan"), 0
    m = sum(xs) / len(xs)
    if len(xs) < 2:
        return m, float("nan"), len(xs)
    var = sum((x - m) ** 2 for x in xs) / (len(xs) - 1)
    return m, math.sqrt(var / len(xs)), len(xs)


def fmt(m, e, digits=4):
    if math.isnan(m):
        return ""
    if math.isnan(e):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {e:.{digits}f}"


def main():
    study, out, reference = sys.argv[1], sys.argv[2], sys.argv[3]
    rows = collect(study)
    columns = list(rows[0].keys()) if rows else []
    with open(out + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in sorted(rows, key=lambda r: (r["setting"], r["variant"], r["sample"])):
            w.writerow(r)
    lines = []
    for setting in sorted({r["setting"] for r in rows}):
        mine = [r for r in rows if r["setting"] == setting]
        by = {}
        for r in mine:
            by.setdefault(r["variant"], {})[r["sample"]] = r
        ref = by.get(reference, {})
        lines.append(f"### {setting}\n")
        lines.append(
            f"Means over the samples; the paired differences are against `{reference}` on the same "
            "samples (mean ± standard error of the differences, and how many standard errors).\n"
        )
        lines.append(
            "| variant | samples | Phi(0.01) | Delta Phi (paired) | z | Delta z (paired) | largest eps_dot T0 "
            "| mean eps_dot T0 | sliding | rolling cap | unstable / marginal / stable | in equilibrium "
            "| T0 | wall s |"
        )
        lines.append("|" + "---|" * 14)
        for variant in sorted(by, key=lambda v: (v != "former", v)):
            s = by[variant]
            k = sorted(s)
            phi = mean_err([s[i]["solid_fraction"] for i in k])
            z = mean_err([s[i]["z"] for i in k])

            def paired(key):
                d = [s[i][key] - ref[i][key] for i in k if i in ref]
                m, e, n = mean_err(d)
                if n == 0 or variant == reference:
                    return ""
                sig = "" if math.isnan(e) or e == 0 else f" ({m / e:+.1f} se)"
                return fmt(m, e) + sig + (f", {n} pairs" if n != len(k) else "")

            verdicts = [s[i]["stability"] for i in k]
            lines.append(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |".format(
                    variant,
                    len(k),
                    fmt(*phi[:2]),
                    paired("solid_fraction"),
                    fmt(*z[:2], digits=3),
                    paired("z"),
                    fmt(*mean_err([s[i]["max_strain_rate"] for i in k])[:2], digits=5),
                    fmt(*mean_err([s[i]["mean_strain_rate"] for i in k])[:2], digits=5),
                    fmt(*mean_err([s[i]["sliding_fraction"] for i in k])[:2], digits=4),
                    fmt(*mean_err([s[i]["rolling_fraction"] for i in k])[:2], digits=4),
                    "{} / {} / {}".format(
                        verdicts.count("unstable"),
                        verdicts.count("marginal"),
                        verdicts.count("stable"),
                    ),
                    sum(s[i]["equilibrium"] == "true" for i in k),
                    fmt(*mean_err([s[i]["sim_time"] for i in k])[:2], digits=0),
                    fmt(*mean_err([s[i]["wall_s"] for i in k])[:2], digits=0),
                )
            )
        lines.append("")
    # The figure's table: per setting and dissipation, the mean Phi against the mean largest rate.
    family = {"": "drag 0.05 from the start", "-d0": "no drag during the collapse",
              "-d0.2": "drag 0.2 from the start"}
    means = {}
    for r in rows:
        v = r["variant"]
        if not v.startswith("r") or "-m" in v or "-z" in v:
            continue
        m = re.match(r"^r([0-9.]+e-[0-9]+)(.*)$", v)
        if m is None or m.group(2) not in family:
            continue
        rate, name = m.group(1), family[m.group(2)]
        means.setdefault((r["setting"], name, rate), []).append(r)
    with open(out + "-means.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["series", "max_strain_rate", "solid_fraction", "solid_fraction_err", "samples"])
        for (setting, name, rate), rs in sorted(
            means.items(), key=lambda kv: (kv[0][0], kv[0][1], float(kv[0][2]))
        ):
            m, e, n = mean_err([r["solid_fraction"] for r in rs])
            x, _, _ = mean_err([r["max_strain_rate"] for r in rs])
            w.writerow([f"{setting}: {name}", f"{x:.5g}", f"{m:.5f}", "" if math.isnan(e) else f"{e:.5f}", n])
    with open(out + "-tables.md", "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
