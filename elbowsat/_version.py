"""The package version, and the versions a run records for reproducibility."""

from __future__ import annotations

__version__ = "0.1.0"


def versions() -> dict[str, str]:
    """Versions of elbowsat, Pinocchio and NumPy, for reproducibility."""
    import numpy as np
    import pinocchio as pin

    return {"elbowsat": __version__, "pinocchio": str(pin.__version__), "numpy": np.__version__}
