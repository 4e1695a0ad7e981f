#!/usr/bin/env python3
"""Per-agent accuracy on held-out logs, from the unchanged `hivt-client eval --csv`.

The client scores every forecast agent whose 60 future steps are all known and writes aggregate
rows. To score groups the client does not know (moving agents) and to count logs and bootstrap
over agents and logs, `prepare` writes one copy of each scene per scored agent in which only that
agent keeps its future rows: the request (steps 0-49 of every agent) is the same for every copy,
so the forecast is the same, and the client's "all" rows of a copy are that one agent's error.

  accuracy_report.py prepare --out WORK SCENE_DIR...
      WORK/scenes/<scene>/ (the scene as the client reads it: scenario_as_pit.csv where the scene
      has one, i.e. nuScenes), WORK/agents/<scene>/<n>/ (one per agent with a complete future),
      WORK/manifest.csv (scene, log, dataset, OSM covered, track, type, category, moving, ...);
      --scenes-only: WORK/scenes/ alone
  accuracy_report.py report --work WORK [--cards DIR] [--md FILE] [--csv FILE]
      reads WORK/runs/<run>/<scene>/<n>.csv (one client --csv per agent copy and run) and writes
      the tables: per scene set and group, agent and log counts, minADE/minFDE/MR at k = 1 and 6,
      bootstrap intervals of the error ratios against constant velocity and no map, per log.

Groups: focal (category 3), scored (2-3), vehicles (type vehicle), moving (the last 2 s of history,
steps 29-49, cover at least 2 m: the distance between the first and the last observed position in
them), moving vehicles, all (every agent the client scores).
"""
import argparse
import csv
import json
import math
import os
import random
import re
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import splits  # noqa: E402

HISTORY = 50
TOTAL = 110
MOVING_FROM = 29  # 2 s before the present step 49
MOVING_M = 2.0
GROUPS = ("focal", "scored", "vehicles", "moving", "moving vehicles", "all")
BOOTSTRAP = 2000


def in_group(agent, group):
    vehicle = agent["object_type"] == "vehicle"
    moving = agent["moving"] == "1"
    return {"focal": agent["category"] == "3",
            "scored": agent["category"] in ("2", "3"),
            "vehicles": vehicle,
            "moving": moving,
            "moving vehicles": moving and vehicle,
            "all": True}[group]


def displacement_2s(steps):
    """Distance between the first and last observed positions of steps 29-49 (0 if fewer than 2)."""
    seen = [steps[t] for t in range(MOVING_FROM, HISTORY) if t in steps]
    return math.dist(seen[0], seen[-1]) if len(seen) >= 2 else 0.0


def scene_csv(scene_dir):
    as_pit = os.path.join(scene_dir, "scenario_as_pit.csv")
    return as_pit if os.path.exists(as_pit) else os.path.join(scene_dir, "scenario.csv")


def link_map(scene_dir, out_dir):
    for name in sorted(os.listdir(scene_dir)):
        if name.startswith("log_map_archive_") and name.endswith(".json"):
            os.symlink(os.path.realpath(os.path.join(scene_dir, name)), os.path.join(out_dir, name))


def write_scene(out_dir, header, lines, scene_dir, log):
    os.makedirs(out_dir)
    with open(os.path.join(out_dir, "scenario.csv"), "w", encoding="utf-8") as f:
        f.write(header)
        f.writelines(lines)
    link_map(scene_dir, out_dir)
    with open(os.path.join(out_dir, "meta.json"), "w", encoding="utf-8") as f:
        json.dump({"log": log, "source": os.path.realpath(scene_dir)}, f)


def prepare(out, scene_dirs, scenes_only=False):
    for sub in ("scenes", "agents"):
        shutil.rmtree(os.path.join(out, sub), ignore_errors=True)
    rows = []
    for scene_dir in scene_dirs:
        name = os.path.basename(os.path.normpath(scene_dir))
        log = splits.log_of_scene(scene_dir)
        path = scene_csv(scene_dir)
        with open(path, encoding="utf-8") as f:
            header = f.readline()
            lines = f.readlines()
        columns = next(csv.reader([header]))
        col = {c: i for i, c in enumerate(columns)}
        parsed = []  # (line, track, step)
        tracks = {}
        for line in lines:
            r = next(csv.reader([line]))
            track, step = r[col["track_id"]], int(r[col["timestep"]])
            parsed.append((line, track, step))
            t = tracks.setdefault(track, {"type": r[col["object_type"]],
                                          "category": r[col["object_category"]], "steps": {}})
            t["steps"][step] = (float(r[col["position_x"]]), float(r[col["position_y"]]))
        # nuScenes positions lie in no OSM region (data/nuscenes/README.md)
        osm = not os.path.basename(path).startswith("scenario_as_pit")
        write_scene(os.path.join(out, "scenes", name), header, lines, scene_dir, log)
        if scenes_only:
            continue
        n = 0
        for track, t in tracks.items():
            if not all(s in t["steps"] for s in range(HISTORY, TOTAL)):
                continue
            agent_dir = os.path.join(out, "agents", name, str(n))
            keep = [line for line, tr, step in parsed if step < HISTORY or tr == track]
            write_scene(agent_dir, header, keep, scene_dir, log)
            d = displacement_2s(t["steps"])
            rows.append({"scene": name, "log": log, "dataset": os.path.basename(
                os.path.dirname(os.path.realpath(scene_dir))), "osm": int(osm), "agent": n,
                "track_id": track, "object_type": t["type"], "category": t["category"],
                "displacement_2s_m": f"{d:.3f}", "moving": int(d >= MOVING_M)})
            n += 1
    if scenes_only:
        print(f"{len(scene_dirs)} scenes -> {out}/scenes")
        return
    with open(os.path.join(out, "manifest.csv"), "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"{len(rows)} agents in {len(scene_dirs)} scenes -> {out}")


def read_agent_csv(path):
    """{k: (minADE, minFDE, miss)} of the one agent a copy scores, None if it was not scored."""
    if not os.path.exists(path):
        return None
    out = {}
    with open(path, encoding="utf-8") as f:
        for r in csv.DictReader(f):
            if r["group"] == "all" and r["class"] == "all" and r["horizon_s"] == "6" and \
                    int(r["count"]) == 1:
                out[int(r["k"])] = (float(r["min_ade_m"]), float(r["min_fde_m"]),
                                    float(r["miss_rate"]))
    return out if 1 in out and 6 in out else None


def mean(values):
    return sum(values) / len(values) if values else float("nan")


def percentile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, max(0, int(round(q * (len(values) - 1)))))]


def bootstrap_ratio(agents, num, den, by_log, rng):
    """95 % interval of mean(num minFDE6) / mean(den minFDE6), resampling agents or whole logs."""
    if by_log:
        logs = sorted({a["log"] for a in agents})
        if len(logs) < 3:  # two logs give three resamples: no interval
            return None
        members = {log: [a for a in agents if a["log"] == log] for log in logs}
    ratios = []
    for _ in range(BOOTSTRAP):
        if by_log:
            sample = [a for log in rng.choices(logs, k=len(logs)) for a in members[log]]
        else:
            sample = rng.choices(agents, k=len(agents))
        d = sum(a["runs"][den][6][1] for a in sample)
        if d > 0:
            ratios.append(sum(a["runs"][num][6][1] for a in sample) / d)
    return (percentile(ratios, 0.025), percentile(ratios, 0.975)) if ratios else None


def fmt_ratio(point, interval):
    text = f"{100 * (1 - point):+.0f} %"
    if interval:
        text += f" [{100 * (1 - interval[1]):+.0f}, {100 * (1 - interval[0]):+.0f}]"
    return text


def card_provenance(cards_dir, log, city):
    """What each shipped model's card says it trained on, for one log."""
    out = {}
    for model in sorted(os.listdir(cards_dir)):
        card_path = os.path.join(cards_dir, model, "card.json")
        if not os.path.exists(card_path):
            continue
        with open(card_path, encoding="utf-8") as f:
            train = json.load(f)["data"]["train"]
        windows = {n for n in train if splits.WINDOW.sub("", n) == log}
        drawn = sum(1 for n in train if re.fullmatch(rf"hd_{re.escape(log[:8])}_\d+", n))
        osm = sum(1 for n in train if city and re.fullmatch(rf"osm_{city}_\d+", n))
        out[model] = (len(windows), drawn, osm)
    return out


def split_by_cards(work, cards, sets):
    """Each (title, scenes) as up to three sets by what any model card trained on: nothing of the
    log (unseen), synthetic scenes on its HD map or OSM region (streets trained), its windows."""
    with open(os.path.join(work, "manifest.csv"), encoding="utf-8") as f:
        agents = list(csv.DictReader(f))
    kinds = (("unseen: no shipped weights trained on the log, its map or its city's OSM region",
              0), ("agents unseen, streets trained: synthetic training scenes on its map", 1),
             ("seen: the shipped weights trained on windows of the log", 2))
    out = []
    for title, members in sets:
        by_kind = {k: set() for _, k in kinds}
        for scene in sorted(members):
            a = next((x for x in agents if x["scene"] == scene), None)
            if a is None:
                continue
            prov = card_provenance(cards, a["log"], city_of(a) if a["osm"] == "1" else None)
            windows = max((p[0] for p in prov.values()), default=0)
            streets = max((p[1] + p[2] for p in prov.values()), default=0)
            by_kind[2 if windows else 1 if streets else 0].add(scene)
        out += [(f"{title} — {label}", by_kind[k]) for label, k in kinds if by_kind[k]]
    return out


def city_of(agent):
    """The AV2 city code of a scene's OSM region (the bundled ATX, MIA, PIT regions)."""
    if agent["dataset"] == "av2":
        return "ATX"
    return "MIA" if agent["log"].startswith("3b3570b4") else "PIT"


def report(work, cards, md_path, csv_path, sets):
    with open(os.path.join(work, "manifest.csv"), encoding="utf-8") as f:
        agents = list(csv.DictReader(f))
    runs_dir = os.path.join(work, "runs")
    runs = sorted(os.listdir(runs_dir))
    for a in agents:
        a["runs"] = {}
        for run in runs:
            scored = read_agent_csv(os.path.join(runs_dir, run, a["scene"], a["agent"] + ".csv"))
            if scored:
                a["runs"][run] = scored
    rng = random.Random(2022)
    md = []
    rows = []
    for title, members in sets:
        chosen = [a for a in agents if a["scene"] in members]
        present = [r for r in runs if any(r in a["runs"] for a in chosen)]
        # Every run on the same agents: those that every run present here scored.
        chosen = [a for a in chosen if all(r in a["runs"] for r in present)]
        if not chosen:
            continue
        md.append(f"### {title}\n")
        md.append("minADE / minFDE (m) / MR at 6 s; agents and distinct logs per group.\n")
        md.append("| group | agents | logs | k | " + " | ".join(present) + " |")
        md.append("|---|---|---|---|" + "---|" * len(present))
        for group in GROUPS:
            g = [a for a in chosen if in_group(a, group)]
            if not g:
                continue
            logs = len({a["log"] for a in g})
            for k in (1, 6):
                cells = []
                for run in present:
                    ade = mean([a["runs"][run][k][0] for a in g])
                    fde = mean([a["runs"][run][k][1] for a in g])
                    mr = mean([a["runs"][run][k][2] for a in g])
                    cells.append(f"{ade:.2f} / {fde:.2f} / {mr:.2f}")
                    rows.append({"set": title, "group": group, "agents": len(g), "logs": logs,
                                 "run": run, "k": k, "min_ade_m": f"{ade:.4f}",
                                 "min_fde_m": f"{fde:.4f}", "miss_rate": f"{mr:.4f}"})
                md.append(f"| {group} | {len(g)} | {logs} | {k} | " + " | ".join(cells) + " |")
        md.append("")
        baselines = [b for b in ("constant-velocity", "hivt64-none") if b in present]
        models = [r for r in present if r.startswith("hivt64-")]
        if baselines:
            md.append("minFDE6 reduction (positive: lower error) with 95 % bootstrap intervals, "
                      f"{BOOTSTRAP} resamples of agents / of whole logs:\n")
            md.append("| group | agents | logs | comparison | reduction, over agents | over logs |")
            md.append("|---|---|---|---|---|---|")
            for group in GROUPS:
                g = [a for a in chosen if in_group(a, group)]
                if not g:
                    continue
                logs = len({a["log"] for a in g})
                for base in baselines:
                    for model in models:
                        if model == base:
                            continue
                        d = sum(a["runs"][base][6][1] for a in g)
                        if d <= 0:
                            continue
                        point = sum(a["runs"][model][6][1] for a in g) / d
                        by_agent = bootstrap_ratio(g, model, base, False, rng)
                        by_log = bootstrap_ratio(g, model, base, True, rng)
                        md.append(f"| {group} | {len(g)} | {logs} | {model} vs {base} | "
                                  f"{fmt_ratio(point, by_agent)} | "
                                  f"{fmt_ratio(point, by_log) if by_log else '– (under 3 logs)'} |")
            md.append("")
        md.append("Per log, minFDE6 (m) of all / vehicles / moving agents:\n")
        md.append("| log | agents (veh, moving) | " + " | ".join(present) + " |")
        md.append("|---|---|" + "---|" * len(present))
        for log in sorted({a["log"] for a in chosen}):
            g = [a for a in chosen if a["log"] == log]
            parts = [g, [a for a in g if in_group(a, "vehicles")],
                     [a for a in g if in_group(a, "moving")]]
            cells = [" / ".join(f"{mean([a['runs'][r][6][1] for a in p]):.2f}" if p else "–"
                                for p in parts) for r in present]
            md.append(f"| {log} | {len(parts[0])} ({len(parts[1])}, {len(parts[2])}) | "
                      + " | ".join(cells) + " |")
        md.append("")
        if cards:
            md.append("What the shipped weights' cards list as training data for these logs "
                      "(windows of the log / synthetic scenes on its HD map / synthetic scenes "
                      "on its city's OSM region):\n")
            models = sorted(m for m in os.listdir(cards)
                            if os.path.exists(os.path.join(cards, m, "card.json")))
            md.append("| log | " + " | ".join(models) + " |")
            md.append("|---|" + "---|" * len(models))
            for log in sorted({a["log"] for a in chosen}):
                a0 = next(a for a in chosen if a["log"] == log)
                prov = card_provenance(cards, log, city_of(a0) if a0["osm"] == "1" else None)
                md.append(f"| {log} | " + " | ".join(
                    "{} / {} / {}".format(*prov.get(m, (0, 0, 0))) for m in models) + " |")
            md.append("")
    text = "\n".join(md) + "\n"
    if md_path:
        with open(md_path, "w", encoding="utf-8") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    if csv_path and rows:
        with open(csv_path, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("prepare")
    p.add_argument("--out", required=True)
    p.add_argument("--scenes-only", action="store_true",
                   help="only WORK/scenes/ (the scenes as hivt-train and the client read them)")
    p.add_argument("scene_dirs", nargs="+")
    r = sub.add_parser("report")
    r.add_argument("--work", required=True)
    r.add_argument("--cards", help="directory of model folders with card.json (models/)")
    r.add_argument("--md")
    r.add_argument("--csv")
    r.add_argument("--split-by-cards", action="store_true",
                   help="split each set by what the model cards list as training data: unseen, "
                   "streets trained (scenes drawn on its map), windows trained")
    r.add_argument("--set", action="append", default=[], metavar="TITLE=SCENE,SCENE",
                   help="a table over these scenes (default: one table over all)")
    args = parser.parse_args(argv)
    if args.command == "prepare":
        prepare(args.out, args.scene_dirs, args.scenes_only)
        return 0
    sets = []
    for spec in args.set:
        title, _, names = spec.partition("=")
        sets.append((title, set(names.split(","))))
    if not sets:
        with open(os.path.join(args.work, "manifest.csv"), encoding="utf-8") as f:
            sets = [("all scenes", {a["scene"] for a in csv.DictReader(f)})]
    if args.split_by_cards and args.cards:
        sets = split_by_cards(args.work, args.cards, sets)
    report(args.work, args.cards, args.md, args.csv, sets)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
