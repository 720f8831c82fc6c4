"""Options of `dualcrane run` as a user combines them."""

import csv

from .test_cli import _cli


def test_record_given_twice_records_both_lists(fmu_dir, tmp_path):
    """``--record A --record B C``: the lists add up (the second used to replace the first)."""
    out = tmp_path / "rec.csv"
    _cli(["run", "--scenario", "Default", "--control", "on", "--stop-time", "0.05", "--output", str(out), "--quiet",
          "--plots", "none", "--record", "plant.payload_x", "--record", "plant.payload_z", "ship.z"], tmp_path, fmu_dir)
    with open(out, newline="") as f:
        header = next(csv.reader(f))
    assert header == ["time", "plant.payload_x", "plant.payload_z", "ship.z"]
