"""Small native helpers compiled on first use: one builder for the project's C and C++ shims
(``parscale/native/jsonfast.c``, ``liggghts/native/fix_external_callback.cpp``).

A source is compiled into ``<its folder>/build/<stem>-<hash>.so``, the hash taken over the
source and the flags, so an edited source builds anew and a built one is reused; the library is
written under a temporary name and renamed, so a concurrent build finds a whole file or none.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Sequence


class NativeBuildError(RuntimeError):
    """No compiler, or the compiler refused the source (its messages are in the text)."""


def built_library(source: Path, flags: Sequence[str], compilers: Sequence[str], *,
                  before: Sequence[str] = (), after: Sequence[str] = ()) -> Path:
    """The shared library of ``source`` (compiled if missing). ``flags`` are part of the
    hash; ``before`` (e.g. include folders) go before the source and ``after`` (libraries)
    after the output, neither hashed."""
    source = Path(source)
    key = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()[:12]
    build = source.parent / "build"
    target = build / f"{source.stem}-{key}.so"
    if target.is_file():
        return target
    compiler = next((found for name in compilers if (found := shutil.which(name))), None)
    if compiler is None:
        raise NativeBuildError(f"no compiler ({' or '.join(compilers)}) on PATH")
    build.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=build) as scratch:
        partial = Path(scratch) / target.name
        done = subprocess.run([compiler, *flags, *before, str(source), "-o", str(partial),
                               *after], capture_output=True, text=True)
        if done.returncode != 0:
            raise NativeBuildError(f"compiling {source.name} failed:\n{done.stderr[-2000:]}")
        os.replace(partial, target)
    return target
