#!/usr/bin/env python3
"""The split by log in scripts/: splits.py and eval-accuracy.sh refuse a log in two split files
(exit 2 naming it) before anything is built or run; the committed models/split-*.txt are
disjoint; a scene's log follows hivt-train's rule; accuracy_report.py scores each agent of its
own copy and counts agents and logs per group (moving: 2 m over the last 2 s of history).

  split_scripts_test.py --source-dir DIR
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import unittest

SOURCE = None


def run(*args, **kwargs):
    return subprocess.run(list(args), capture_output=True, text=True, cwd=SOURCE, **kwargs)


def write_splits(directory, train, validation, test):
    for name, logs in (("train", train), ("validation", validation), ("test", test)):
        with open(os.path.join(directory, f"split-{name}.txt"), "w") as f:
            f.write(f"# {name}\n" + "".join(log + "\n" for log in logs))


class SplitCheck(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def test_committed_splits_are_disjoint(self):
        result = run(sys.executable, "scripts/splits.py", "check")
        self.assertEqual(result.returncode, 0, result.stderr)

    def test_splits_py_refuses_a_log_in_two_sets(self):
        write_splits(self.dir, ["av2_sensor/aaaa", "av2_sensor/bbbb"], ["nuscenes/scene-0001"],
                     ["av2_sensor/bbbb"])
        result = run(sys.executable, "scripts/splits.py", "check", "--splits", self.dir)
        self.assertEqual(result.returncode, 2)
        self.assertIn("log bbbb: in split-train.txt:3 and split-test.txt:2", result.stderr)
        # A log named by another dataset path is still the same log.
        write_splits(self.dir, ["av2_sensor/aaaa"], ["elsewhere/aaaa"], [])
        result = run(sys.executable, "scripts/splits.py", "check", "--splits", self.dir)
        self.assertEqual(result.returncode, 2)
        self.assertIn("log aaaa:", result.stderr)
        write_splits(self.dir, ["av2_sensor/aaaa"], ["nuscenes/scene-0001"], ["av2/cccc"])
        self.assertEqual(run(sys.executable, "scripts/splits.py", "check", "--splits",
                             self.dir).returncode, 0)

    def test_eval_accuracy_refuses_a_log_in_two_sets_before_running(self):
        write_splits(self.dir, ["av2_sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6"],
                     ["nuscenes/scene-0103"], ["av2_sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6"])
        out = os.path.join(self.dir, "out")
        result = run("bash", "scripts/eval-accuracy.sh", "--splits", self.dir, "--no-build", out,
                     env=dict(os.environ, HIVT_SHARED_DIR=os.path.join(self.dir, "no-shared")))
        self.assertEqual(result.returncode, 2, result.stdout + result.stderr)
        self.assertIn("log 3b3570b4-7b0b-3268-a571-b0889dbf40b6: in split-train.txt:2 and "
                      "split-test.txt:2", result.stderr)
        self.assertFalse(os.path.exists(out))  # nothing evaluated or written

    def test_scene_log_rule(self):
        def scene(name, meta=None):
            d = os.path.join(self.dir, name)
            os.makedirs(d)
            if meta is not None:
                with open(os.path.join(d, "meta.json"), "w") as f:
                    json.dump(meta, f)
            return d
        window = scene("3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020")
        scenario = scene("0a1e6f0a-1817-4a98-b02e-db8c9327d151", {"city": "austin"})
        nuscenes = scene("scene-0103_w000", {"scene": "scene-0103"})
        synthetic = scene("hd_3b3570b4_000007", {"log": "3b3570b4-7b0b-3268-a571-b0889dbf40b6"})
        linked = scene("hd_0a1e6f0a_000001")
        os.symlink(os.path.join(scenario, "log_map_archive_x.json"),
                   os.path.join(linked, "log_map_archive_x.json"))
        open(os.path.join(scenario, "log_map_archive_x.json"), "w").close()
        result = run(sys.executable, "scripts/splits.py", "log", window, scenario, nuscenes,
                     synthetic, linked)
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout.split(), [
            "3b3570b4-7b0b-3268-a571-b0889dbf40b6", "0a1e6f0a-1817-4a98-b02e-db8c9327d151",
            "scene-0103", "3b3570b4-7b0b-3268-a571-b0889dbf40b6",
            "0a1e6f0a-1817-4a98-b02e-db8c9327d151"])


HEADER = ("observed,track_id,object_type,object_category,timestep,position_x,position_y,heading,"
          "velocity_x,velocity_y,scenario_id,focal_track_id,city\n")


def scenario(path, tracks):
    """tracks: {id: (type, category, speed m/s, steps)}: straight along x at the speed."""
    with open(path, "w") as f:
        f.write(HEADER)
        for track, (kind, category, speed, steps) in tracks.items():
            for t in steps:
                f.write(f"{t < 50},{track},{kind},{category},{t},{speed * t / 10:.3f},0.0,0.0,"
                        f"{speed},0.0,s,F,pittsburgh\n")


class AccuracyReport(unittest.TestCase):
    def test_agent_copies_groups_and_counts(self):
        with tempfile.TemporaryDirectory() as tmp:
            scenes = []
            for name, log in (("logA_s000", "logA"), ("logB_s000", "logB")):
                d = os.path.join(tmp, "data", name)
                os.makedirs(d)
                scenario(os.path.join(d, "scenario.csv"), {
                    "F": ("vehicle", 3, 5.0, range(110)),         # moving focal vehicle
                    "P": ("vehicle", 1, 0.5, range(110)),         # 1 m in 2 s: not moving
                    "W": ("pedestrian", 2, 1.2, range(110)),      # 2.4 m in 2 s: moving
                    "G": ("vehicle", 0, 5.0, range(60)),          # no complete future
                })
                scenes.append(d)
            work = os.path.join(tmp, "work")
            result = run(sys.executable, "scripts/accuracy_report.py", "prepare", "--out", work,
                         *scenes)
            self.assertEqual(result.returncode, 0, result.stderr)
            with open(os.path.join(work, "manifest.csv")) as f:
                manifest = list(csv.DictReader(f))
            self.assertEqual([(m["log"], m["track_id"], m["moving"]) for m in manifest],
                             [("logA", "F", "1"), ("logA", "P", "0"), ("logA", "W", "1"),
                              ("logB", "F", "1"), ("logB", "P", "0"), ("logB", "W", "1")])
            # Each copy: every track's history, the future of its own agent only.
            with open(os.path.join(work, "agents", "logA_s000", "1", "scenario.csv")) as f:
                rows = list(csv.DictReader(f))
            self.assertEqual({r["track_id"] for r in rows if int(r["timestep"]) >= 50}, {"P"})
            self.assertEqual(sum(1 for r in rows if int(r["timestep"]) < 50), 3 * 50 + 50)
            # Fake client CSVs: the model's minFDE is half constant velocity's, for every agent.
            for m in manifest:
                for run_name, fde in (("constant-velocity", 2.0), ("hivt64-hd", 1.0)):
                    d = os.path.join(work, "runs", run_name, m["scene"])
                    os.makedirs(d, exist_ok=True)
                    with open(os.path.join(d, m["agent"] + ".csv"), "w") as f:
                        f.write("label,group,class,k,horizon_s,count,min_ade_m,min_fde_m,"
                                "miss_rate,brier_min_fde_m\n")
                        for k in (1, 6):
                            f.write(f"x,all,all,{k},6,1,{fde / 2},{fde * (7 - k)},0,0\n")
            md = os.path.join(tmp, "report.md")
            result = run(sys.executable, "scripts/accuracy_report.py", "report", "--work", work,
                         "--md", md, "--set", "both=logA_s000,logB_s000")
            self.assertEqual(result.returncode, 0, result.stderr)
            with open(md) as f:
                text = f.read()
            self.assertIn("| moving | 4 | 2 | 6 | 1.00 / 2.00 / 0.00 | 0.50 / 1.00 / 0.00 |", text)
            self.assertIn("| vehicles | 4 | 2 | 1 |", text)
            self.assertIn("| focal | 2 | 2 | 6 |", text)
            self.assertIn("| moving vehicles | 2 | 2 | hivt64-hd vs constant-velocity | +50 % "
                          "[+50, +50] | – (under 3 logs) |", text)
            self.assertIn("| logA | 3 (2, 2) | 2.00 / 2.00 / 2.00 | 1.00 / 1.00 / 1.00 |", text)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--source-dir", required=True)
    args, rest = parser.parse_known_args()
    SOURCE = os.path.abspath(args.source_dir)
    unittest.main(argv=[sys.argv[0]] + rest)
