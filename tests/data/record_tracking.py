"""Record ``tracking_record.json``: the RMS ‖p‖ of every case of tests/sim/test_tracking_record.py.

Usage (from the repository root)::

    PYTHONPATH=. python tests/data/record_tracking.py

Run it in the commit that changes a default, and say in CHANGELOG.md which figures moved and why.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))  # tests/sim/: the test module
from test_tracking_record import CASES, RECORD, run_case

from elbowsat._version import versions


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    with ProcessPoolExecutor(2) as pool:
        runs = dict(zip(CASES, pool.map(run_case, CASES), strict=True))
    cases = {name: {"rms": run["rms"], "status": run["status"]} for name, run in runs.items()}
    record = {"recorded_on": f"HEAD {commit} and the change being committed", "versions": versions(), "cases": cases}
    RECORD.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    for name, case in cases.items():
        print(f"{name:24s} {case['rms']:.6g} rad  {case['status']}")


if __name__ == "__main__":
    main()
