"""Modules imported on first use: ``python -m parscale run`` on a ParScale folder with the
exponential integrator needs neither numba (parscale.kernels, ~0.15 s to import) nor scipy.linalg
(~0.3 s), so they are loaded only when an attribute is first read."""
from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_module(name: str) -> ModuleType:
    """``name`` as a module whose code runs on first attribute access (the same object
    ``import name`` returns afterwards)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
