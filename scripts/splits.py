#!/usr/bin/env python3
"""The train / validation / test split by log (models/split-*.txt).

Each split file names logs, one per line, as <dataset>/<log> under the shared data directory
(`#` starts a comment). A log's scenes are the directories <log> (an AV2 scenario), <log>_sNNN
(the windows of an AV2 sensor log) and <log>_wNNN (nuScenes windows) of data/<dataset>/.

  splits.py check [--splits DIR]
      exit 2 naming the first log that two split files share (0 when they are disjoint)
  splits.py scenes SET [--splits DIR] [--shared DIR] [--first-window]
      the scene directories of SET's logs, one per line (--first-window: the first window of
      each log only; the windows of one log overlap in time)
  splits.py log SCENE_DIR...
      the log of each scene directory, the rule hivt-train applies: meta.json "log" (synthetic
      scenes: the log whose map they were drawn on), else meta.json "scene" (nuScenes), else the
      log of the directory a linked log_map_archive_*.json lies in, else the directory's name
      without a window suffix _sNNN / _wNNN
"""
import argparse
import json
import os
import re
import sys

SETS = ("train", "validation", "test")
WINDOW = re.compile(r"_[sw]\d+$")


def read_split(path):
    """[(line number, "<dataset>/<log>")] of one split file."""
    entries = []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            entry = line.split("#", 1)[0].strip()
            if entry:
                entries.append((number, entry.rstrip("/")))
    return entries


def log_of_entry(entry):
    return entry.rsplit("/", 1)[-1]


def split_paths(splits_dir):
    return {name: os.path.join(splits_dir, f"split-{name}.txt") for name in SETS}


def check(splits_dir):
    """None when no log is in two split files, else the message naming the log."""
    seen = {}  # log -> (file, line)
    for name, path in split_paths(splits_dir).items():
        if not os.path.exists(path):
            return f"{path}: missing (the split needs {', '.join(SETS)})"
        for number, entry in read_split(path):
            log = log_of_entry(entry)
            where = (os.path.basename(path), number)
            if log in seen and seen[log][0] != where[0]:
                first = seen[log]
                return (f"log {log}: in {first[0]}:{first[1]} and {where[0]}:{where[1]}; a log, "
                        "with all its windows and the scenes drawn on its map, belongs to one "
                        "split")
            seen.setdefault(log, where)
    return None


def scenes(splits_dir, name, shared, first_window=False):
    out = []
    for _, entry in read_split(split_paths(splits_dir)[name]):
        dataset, _, log = entry.rpartition("/")
        parent = os.path.join(shared, "data", dataset)
        found = sorted(d for d in os.listdir(parent)
                       if (d == log or (d.startswith(log + "_") and WINDOW.fullmatch(d[len(log):])))
                       and os.path.isfile(os.path.join(parent, d, "scenario.csv")))
        if not found:
            raise FileNotFoundError(f"{entry}: no scene directory under {parent}")
        out += [os.path.join(parent, d) for d in (found[:1] if first_window else found)]
    return out


def _log_of_directory(scene_dir):
    meta = os.path.join(scene_dir, "meta.json")
    if os.path.exists(meta):
        try:
            with open(meta, encoding="utf-8") as f:
                data = json.load(f)
        except ValueError:
            data = None
        for key in ("log", "scene"):
            if isinstance(data, dict) and isinstance(data.get(key), str) and data[key]:
                return data[key]
    name = os.path.basename(os.path.normpath(scene_dir))
    return WINDOW.sub("", name)


def log_of_scene(scene_dir):
    if not os.path.exists(os.path.join(scene_dir, "meta.json")):
        for name in sorted(os.listdir(scene_dir)):
            path = os.path.join(scene_dir, name)
            if name.startswith("log_map_archive_") and name.endswith(".json") and \
                    os.path.islink(path):
                return _log_of_directory(os.path.dirname(os.path.realpath(path)))
    return _log_of_directory(scene_dir)


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check")
    c.add_argument("--splits", default=os.path.join(here, "..", "models"))
    s = sub.add_parser("scenes")
    s.add_argument("set", choices=SETS)
    s.add_argument("--splits", default=os.path.join(here, "..", "models"))
    s.add_argument("--shared", default=os.environ.get("HIVT_SHARED_DIR",
                                                      os.path.join(here, "..", "..", "shared")))
    s.add_argument("--first-window", action="store_true")
    g = sub.add_parser("log")
    g.add_argument("scene_dirs", nargs="+")
    args = parser.parse_args(argv)
    if args.command == "check":
        problem = check(args.splits)
        if problem:
            print(f"error: {problem}", file=sys.stderr)
            return 2
        return 0
    if args.command == "scenes":
        problem = check(args.splits)
        if problem:
            print(f"error: {problem}", file=sys.stderr)
            return 2
        try:
            for d in scenes(args.splits, args.set, args.shared, args.first_window):
                print(d)
        except (OSError, FileNotFoundError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        return 0
    for d in args.scene_dirs:
        print(log_of_scene(d))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
