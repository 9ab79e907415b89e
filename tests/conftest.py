"""Test set-up shared by every package: headless plots, floating-point errors raise, fixed seeds."""
import os
import sys
from pathlib import Path

# Test modules are imported by path (--import-mode=importlib, so equal basenames in different
# folders do not clash); the helper modules that tests import by name live beside them.
sys.path.insert(0, str(Path(__file__).parent))  # shared helpers such as mpi_launch
for _folder in sorted(Path(__file__).parent.iterdir()):
    if _folder.is_dir() and not _folder.name.startswith((".", "_")):
        sys.path.insert(0, str(_folder))

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _numpy_errors_raise_and_seed():
    np.random.seed(20170101)
    with np.errstate(all="raise", under="ignore"):
        yield


@pytest.hookimpl(wrapper=True)
def pytest_collect_file(file_path, parent):
    """``--doctest-modules`` (pyproject) is for the packages, which ./Alltest names: the helper
    scripts beside the tests (``mpi_*.py`` run at import) are not doctest modules."""
    collected = yield
    return [item for item in collected if type(item).__name__ != "DoctestModule"]
