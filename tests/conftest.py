"""Test set-up shared by every package: headless plots, floating-point errors raise, fixed seeds."""
import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _numpy_errors_raise_and_seed():
    np.random.seed(20170101)
    with np.errstate(all="raise", under="ignore"):
        yield
