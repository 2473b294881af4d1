"""Record ``simulator_reference.npz``: every series and the counts of the runs of test_simulator_reference.py.

Usage (from the repository root, on the commit whose runs are the reference)::

    PYTHONPATH=. python tests/data/record_simulator_fixture.py [COMMIT]   # COMMIT: outside a git checkout

The file in the repository was recorded with the code of commit b959246 (main before issue 14's
simulator changes), with the compiled (numba) controller kernel; its ``environment`` entry names the
versions and the CPU (see ``test_simulator_reference.environment``). To record on an older commit,
copy this script, ``tests/sim/test_simulator_reference.py`` and ``tests/conftest.py`` into its checkout.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the conftest the test module imports
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))  # tests/sim/: the test module
from test_simulator_reference import CASES, COUNTS, FIXTURE, environment, run_case


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    commit = commit or (sys.argv[1] if len(sys.argv) > 1 else "unknown")
    arrays: dict[str, np.ndarray] = {"commit": np.array(commit), "environment": np.array(json.dumps(environment()))}
    with tempfile.TemporaryDirectory() as folder:
        for name in CASES:
            result = run_case(name, Path(folder))
            meta = {key: result.info.to_dict()[key] for key in (*COUNTS, "divergence_reason")}
            arrays[f"{name}/meta"] = np.array(json.dumps(meta))
            arrays.update({f"{name}/{key}": np.asarray(value) for key, value in result.arrays().items()})
            print(name, result.steps, "rows", result.status)
    np.savez_compressed(FIXTURE, **arrays)
    print("wrote", FIXTURE, "on commit", commit, "in", environment())


if __name__ == "__main__":
    main()
