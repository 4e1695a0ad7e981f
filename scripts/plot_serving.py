#!/usr/bin/python3
"""Plots `hivt-client bench --csv` rows written by scripts/bench_serving.sh: p50 and p99 latency
against offered load (open loop) and achieved throughput, batching on and off.

usage: plot_serving.py RESULTS.csv OUT.png [--title TITLE]
Needs python3-matplotlib (Debian package)."""
import argparse
import csv
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("csv")
    parser.add_argument("out")
    parser.add_argument("--title", default="hivt-server latency against offered load")
    args = parser.parse_args()

    series = defaultdict(list)
    with open(args.csv, newline="") as f:
        for row in csv.DictReader(f):
            if row["mode"] != "open":
                continue
            series[row["label"]].append(row)

    fig, (latency_ax, throughput_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
    for label, rows in sorted(series.items()):
        rows.sort(key=lambda r: float(r["offered_rps"]))
        spr = float(rows[0]["scenes_per_request"])
        offered = [float(r["offered_rps"]) * spr for r in rows]
        p99 = [float(r["p99_ms"]) for r in rows]
        p50 = [float(r["p50_ms"]) for r in rows]
        achieved = [float(r["throughput_scenes_per_s"]) for r in rows]
        name = label.replace("_open", "").replace("_", " ")
        (line,) = latency_ax.plot(offered, p99, marker="o", label=f"{name} p99")
        latency_ax.plot(offered, p50, marker=".", linestyle="--", color=line.get_color(),
                        label=f"{name} p50")
        throughput_ax.plot(offered, achieved, marker="o", color=line.get_color(), label=name)
    latency_ax.set_xlabel("offered load (scenes/s, Poisson arrivals)")
    latency_ax.set_ylabel("latency (ms, client side)")
    latency_ax.set_yscale("log")
    latency_ax.grid(True, which="both", alpha=0.3)
    latency_ax.legend(fontsize=8)
    throughput_ax.set_xlabel("offered load (scenes/s)")
    throughput_ax.set_ylabel("answered OK (scenes/s)")
    lim = max([0.0] + [float(r["offered_rps"]) * float(r["scenes_per_request"])
                       for rows in series.values() for r in rows])
    throughput_ax.plot([0, lim], [0, lim], color="grey", linewidth=0.8, linestyle=":")
    throughput_ax.grid(True, alpha=0.3)
    throughput_ax.legend(fontsize=8)
    fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
