"""The quick and full plans of the ``./Allrun`` stages, as data: ``stages/plans/<stage>.toml``.

Each file has a ``[quick]`` and a ``[full]`` table (what the stage runs in quick mode, the
default, and in ``--full`` mode), each entry with a comment saying what it is for; tables
outside those two (case lists, say) hold for both modes. A stage reads its plan once:

>>> plan("parscale", full=False)["verification"]["node_counts"]
[5, 7, 9, 13, 17, 25, 33]
>>> plan("parscale", full=True)["verification"]["node_counts"][-2:]
[49, 65]
"""
from __future__ import annotations

import tomllib
from pathlib import Path

#: the folder of the plan files
FOLDER = Path(__file__).resolve().parent


def load(stage: str) -> dict:
    """The whole plan file of ``stage`` (both modes and the shared tables)."""
    with open(FOLDER / f"{stage}.toml", "rb") as stream:
        return tomllib.load(stream)


def plan(stage: str, full: bool) -> dict:
    """The ``[full]`` or ``[quick]`` table of ``stage``'s plan file."""
    return load(stage)["full" if full else "quick"]
