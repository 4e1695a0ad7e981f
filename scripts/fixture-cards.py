#!/usr/bin/python3
"""Writes model cards (docs/model-card.md) for the official-format fixture weights of
../shared/fixtures/hivt, which are read-only and carry none: tests/fixtures/cards/<case>.json,
from each case's config.json and the digest of its weights.pt. Rerun when a fixture changes:
  scripts/fixture-cards.py [SHARED_DIR]"""
import hashlib
import json
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parent.parent
SHARED = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else REPO.parent / "shared")
# The receptive field the tests serve each case at, and whether its weights have the class
# embedding: the fixtures' own configs state neither (the official model has no class input and
# uses local_radius for the lane-actor pairs).
SERVED = {
    "a_hivt64_av1_single": {"map_radius": 50.0},
    "b_hivt64_av1_batch3": {"map_radius": 50.0},
    "c_hivt128_av2_single": {"map_radius": 100.0},
    "d_hivt128_av2_real": {"map_radius": 100.0},
}


def main():
    out_dir = REPO / "tests/fixtures/cards"
    out_dir.mkdir(parents=True, exist_ok=True)
    for case, served in SERVED.items():
        case_dir = SHARED / "fixtures/hivt" / case
        config = json.loads((case_dir / "config.json").read_text())
        model = dict(config["model"])
        model.setdefault("class_input", False)
        model.setdefault("num_classes", 10)
        model.update(served)
        card = {
            "schema": 1,
            "name": case.replace("_", "-"),
            "version": "fixture",
            "trained": False,
            "architecture": "hivt",
            "map_source": "hd",
            "model": model,
            "weights": {
                "file": "weights.pt",
                "sha256": hashlib.sha256((case_dir / "weights.pt").read_bytes()).hexdigest(),
            },
            "commit": "",
            "data": {"source": f"fixtures/hivt/{case} ({config.get('description', '')})"},
        }
        (out_dir / f"{case}.json").write_text(json.dumps(card, indent=2) + "\n")
        print(out_dir / f"{case}.json")


if __name__ == "__main__":
    main()
