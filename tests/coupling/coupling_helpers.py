"""Helpers for the coupling tests (the real LIGGGHTS runs in this pytest process)."""
import shutil
from pathlib import Path

import pytest

needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None,
                                    reason="Debian's liggghts binary is not installed")

#: the small bed of the LIGGGHTS tests: 4 x 15 x 4 d_p, 293 bed spheres + 32 wall spheres
SMALL = dict(length_ratio=4, width_ratio=4, shear_rate_dimensionless=1e-1)

HERE = Path(__file__).parent
