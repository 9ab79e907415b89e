"""Running OpenFOAM (Debian package, v1912) from Python with errors that say what went wrong.

The environment needs only ``WM_PROJECT_DIR`` (the package ships no working bashrc; see
openfoam_cases/tools/functions, the shell helpers every case's Allrun sources). A case's
``./Allrun`` is the one place its sequence of steps is written down; :func:`run_allrun` runs it,
and on failure, or when a log shows divergence or non-convergence, raises
:class:`OpenFOAMError` naming the solver or utility, the time step it reached and the log.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

from pyutils.validation import integer

#: Where the Debian package keeps etc/controlDict.
DEFAULT_PROJECT_DIR = "/usr/share/openfoam"
#: The OpenFOAM case templates under version control (openfoam_cases/ beside the packages).
CASES = Path(__file__).resolve().parent.parent / "openfoam_cases"

_TIME_LINE = re.compile(r"^Time = (\S+)\s*$", re.MULTILINE)
_RESIDUAL_LINE = re.compile(
    r"^(?P<solver>\w+):\s+Solving for (?P<field>\w+), Initial residual = (?P<initial>\S+), "
    r"Final residual = (?P<final>\S+), No Iterations (?P<iterations>\d+)", re.MULTILINE)
_FAILED_STEP = re.compile(r"step failed: (?P<app>\S+).*?see (?P<log>\S+?)\)", re.MULTILINE)
#: solvers whose logs check_solver_log understands -> steady (SIMPLE residual control)
_SOLVERS = {"simpleFoam": True, "chtMultiRegionFoam": False}


class OpenFOAMError(RuntimeError):
    """An OpenFOAM step failed, diverged or did not converge.

    Attributes: ``application`` (solver or utility), ``time`` (the last time step it started,
    or None), ``log`` (path of its log file, or None).
    """

    def __init__(self, application: str, reason: str, time: str | None = None,
                 log: str | os.PathLike | None = None):
        self.application, self.reason, self.time = application, reason, time
        self.log = None if log is None else Path(log)
        where = f" at time step {time}" if time is not None else ""
        see = f"; see {self.log}" if self.log is not None else ""
        super().__init__(f"{application}{where}: {reason}{see}")


def environment() -> dict:
    """os.environ plus WM_PROJECT_DIR, after checking that the OpenFOAM binaries are there."""
    env = dict(os.environ)
    env.setdefault("WM_PROJECT_DIR", DEFAULT_PROJECT_DIR)
    if not Path(env["WM_PROJECT_DIR"], "etc", "controlDict").is_file():
        raise OpenFOAMError("OpenFOAM", f"{env['WM_PROJECT_DIR']}/etc/controlDict not found "
                            "(install the Debian package openfoam, or set WM_PROJECT_DIR)")
    for binary in ("blockMesh", "splitMeshRegions", "simpleFoam", "chtMultiRegionFoam",
                   "foamDictionary", "foamListTimes"):
        if shutil.which(binary, path=env.get("PATH")) is None:
            raise OpenFOAMError(binary, "not found on PATH (install the Debian package openfoam)")
    return env


def generated_case(path: str | os.PathLike) -> bool:
    """Whether ``path`` looks like a case this project generated before cases carried the
    stamp of :func:`pyutils.io.claim_folder`: the generators write ``.tools`` (the path of the
    shell helpers) and ``parameters.json`` into every case, no OpenFOAM case has the first."""
    path = Path(path)
    return (path / ".tools").is_file() and (path / "parameters.json").is_file()


def available() -> bool:
    """Whether OpenFOAM can run here (for skipping tests on machines without it)."""
    try:
        environment()
    except OpenFOAMError:
        return False
    return True


def last_time(log_text: str) -> str | None:
    """The last ``Time = ...`` a solver log reached (None for utilities)."""
    times = _TIME_LINE.findall(log_text)
    return times[-1] if times else None


def residuals(log_text: str) -> list[dict]:
    """Every linear-solver line of a log: solver, field, initial, final, iterations."""
    rows = []
    for match in _RESIDUAL_LINE.finditer(log_text):
        rows.append({"solver": match["solver"], "field": match["field"],
                     "initial": float(match["initial"]), "final": float(match["final"]),
                     "iterations": int(match["iterations"])})
    return rows


def check_solver_log(log: str | os.PathLike, application: str, *, steady: bool = False,
                     max_linear_iterations: int = 1000,
                     converged_fields: dict | None = None) -> dict:
    """Raise OpenFOAMError if a solver log shows a crash, divergence or non-convergence.

    Checks: the run reached ``End``; no NaN/inf residual and no ``Negative initial temperature``
    (the symptom of a diverging energy equation); no linear solve hit ``max_linear_iterations``;
    for a steady solver (``steady=True``) the SIMPLE residual control was met; each field in
    ``converged_fields`` (field -> tolerance) ended with an initial residual below it.
    Returns ``{"last_time": ..., "iterations": ...}``.
    """
    log = Path(log)
    if not log.is_file():
        raise OpenFOAMError(application, "no log written (the step did not start)", log=log)
    text = log.read_text(errors="replace")
    time = last_time(text)
    if "Negative initial temperature" in text:
        raise OpenFOAMError(application, "diverged (negative temperature)", time, log)
    # (the banner's "trapFpe: Floating point exception trapping enabled" is no error)
    if re.search(r"FOAM FATAL|^#\d+\s+Foam::sigFpe", text, re.MULTILINE):
        first = re.search(r"(FOAM FATAL[^\n]*\n[^\n]*\n[^\n]*)", text)
        detail = " ".join(first.group(1).split()) if first else "floating point exception"
        raise OpenFOAMError(application, f"stopped with an error: {detail}", time, log)
    rows = residuals(text)
    for row in rows:
        if not (math.isfinite(row["initial"]) and math.isfinite(row["final"])):
            raise OpenFOAMError(application, f"diverged (residual of {row['field']} is not finite)",
                                time, log)
    # the time step of each residual row, to say where a linear solve gave up
    for match in _RESIDUAL_LINE.finditer(text):
        if int(match["iterations"]) >= max_linear_iterations:
            step = last_time(text[:match.start()])
            raise OpenFOAMError(application, f"linear solver for {match['field']} did not converge "
                                f"({match['iterations']} iterations, final residual "
                                f"{match['final']})", step, log)
    if not re.search(r"^End\s*$", text, re.MULTILINE):
        raise OpenFOAMError(application, "did not finish (no 'End' in the log)", time, log)
    if steady:
        converged = re.search(r"SIMPLE solution converged in (\d+) iterations", text)
        if not converged:
            raise OpenFOAMError(application, f"did not converge: residual control not met within "
                                f"{time} iterations", time, log)
    for field, tolerance in (converged_fields or {}).items():
        last = [row for row in rows if row["field"] == field]
        if not last or last[-1]["initial"] > tolerance:
            value = last[-1]["initial"] if last else None
            raise OpenFOAMError(application, f"{field} did not converge: last initial residual "
                                f"{value} > {tolerance}", time, log)
    return {"last_time": time, "iterations": len(_TIME_LINE.findall(text))}


def run_allrun(case: str | os.PathLike, nprocs: int = 1, timeout: float | None = None,
               progress: Callable[[str], None] | None = None,
               progress_interval: float = 15.0) -> str:
    """Run ``./Allrun [-np N]`` in ``case``; raise OpenFOAMError naming the failed step.

    Returns the script's output. The failing application is taken from the helpers'
    ``step failed: APP (... see LOG)`` line, and its log is examined for the time step reached.
    ``progress`` (e.g. ``print``) gets a line every ``progress_interval`` seconds: the step
    running (the newest log) and the last time step it reached.
    """
    case = Path(case)
    integer("nprocs", nprocs, 1)
    env = environment()
    command = ["./Allrun"] + (["-np", str(nprocs)] if nprocs > 1 else [])
    with tempfile.TemporaryFile("w+") as stdout, tempfile.TemporaryFile("w+") as stderr:
        process = subprocess.Popen(command, cwd=case, env=env, stdout=stdout, stderr=stderr,
                                   text=True)
        started = time.monotonic()
        try:
            while True:
                waited = time.monotonic() - started
                wait = progress_interval if progress else None
                if timeout is not None:
                    wait = min(wait, timeout - waited) if wait else timeout - waited
                try:
                    process.wait(timeout=max(wait, 0.0) if wait is not None else None)
                    break
                except subprocess.TimeoutExpired:
                    if timeout is not None and time.monotonic() - started >= timeout:
                        process.kill()
                        process.wait()
                        raise OpenFOAMError("Allrun", f"timed out after {timeout} s in {case}") \
                            from None
                    if progress:
                        progress(_progress_line(case, time.monotonic() - started))
        except BaseException:  # Ctrl-C: the solver stops with us
            if process.poll() is None:
                process.kill()
                process.wait()
            raise
        stdout.seek(0)
        stderr.seek(0)
        output = stdout.read() + stderr.read()
    if process.returncode != 0:
        failed = _FAILED_STEP.search(output)
        if failed:
            log = Path(failed["log"])
            text = log.read_text(errors="replace") if log.is_file() else ""
            if failed["app"] in _SOLVERS and log.is_file():
                # the solver's own log says best what went wrong (raises if it shows it)
                check_solver_log(log, failed["app"], steady=_SOLVERS[failed["app"]])
            fatal = re.search(r"(FOAM FATAL[^\n]*\n\s*\n?[^\n]*)", text)
            reason = (" ".join(fatal.group(1).split()) if fatal else
                      f"exited with status {process.returncode}")
            if "Negative initial temperature" in text:
                reason = "diverged (negative temperature)"
            raise OpenFOAMError(failed["app"], reason, last_time(text), log)
        raise OpenFOAMError("Allrun", f"exited with status {process.returncode}: "
                            f"{output.strip()[-500:]}")
    return output


def _progress_line(case: Path, elapsed: float) -> str:
    """What a running case is doing: its newest log and the last time step in it."""
    logs = [path for path in case.glob("**/log.*") if path.is_file()]
    if not logs:
        return f"{case.name}: {elapsed:.0f} s, starting"
    newest = max(logs, key=lambda path: path.stat().st_mtime)
    with open(newest, "rb") as stream:  # the tail is enough for the last 'Time = '
        stream.seek(max(0, newest.stat().st_size - 20000))
        reached = last_time(stream.read().decode(errors="replace"))
    step = newest.name.removeprefix("log.")
    return (f"{case.name}: {elapsed:.0f} s, {step}"
            + (f" at Time = {reached}" if reached is not None else ""))
