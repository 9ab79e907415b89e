"""The ``./Allrun`` driver: runs the stages and writes ``results/summary.md``.

A stage is a module with a function ``run(context: StageContext) -> str`` that writes its data
and charts under ``context.directory`` and returns the Markdown section for the summary (charts
embedded with paths relative to ``results/``). Stages are listed in :data:`STAGES`, in the order
they run; later issues add one line each.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from pyutils.cli import main_wrapper
from pyutils.io import (adopt_folder, claim_folder, hold_folder, write_json_atomic,
                        write_text_atomic)
from stages import report

#: stage name -> module holding ``run(context)``; run in this order.
STAGES: dict[str, str] = {
    "parscale": "stages.parscale",
    "sphere_cht": "stages.sphere_cht",
    "sheared_bed": "stages.sheared_bed",
    "coupled_bed": "stages.coupled_bed",
    "fluid_bed": "stages.fluid_bed",
}


@dataclasses.dataclass
class StageContext:
    """What a stage gets: where to write, and how much to do."""

    name: str
    directory: Path  # results/<stage>/, created
    results: Path  # results/
    full: bool  # full mode runs everything; quick mode (default) a representative subset

    def progress(self, message: str) -> None:
        """One line of progress on stderr, prefixed with the stage and the elapsed time."""
        print(f"[{self.name} {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)

    def relative(self, path: Path) -> str:
        """A path as the summary (in results/) refers to it."""
        return os.path.relpath(path, self.results)


@main_wrapper("./Allrun")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="./Allrun", allow_abbrev=False,
                                     description=__doc__.splitlines()[0])
    parser.add_argument("stages", nargs="*",
                        help=f"stages to run (default: all): {', '.join(STAGES)}")
    parser.add_argument("--full", action="store_true", help="full mode: every case (long)")
    parser.add_argument("--results", default="results", help="output folder (default: results/)")
    parser.add_argument("--list", action="store_true", help="list the stages and exit")
    parser.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.list:
        print("\n".join(STAGES))
        return 0
    unknown = [name for name in args.stages if name not in STAGES]
    if unknown:
        parser.error(f"unknown stage(s) {', '.join(unknown)}; known: {', '.join(STAGES)}")
    chosen = args.stages or list(STAGES)
    results = _claim(Path(args.results).resolve(), "summary.md")
    mode = "full" if args.full else "quick"
    if not args.in_process:
        return _run_each_in_a_child(chosen, args, results)
    failures = []
    for name in chosen:
        context = StageContext(name, _claim(results / name, "section.md"), results, args.full)
        context.progress(f"starting ({mode} mode)")
        _record_mode(context.directory, mode, complete=False)  # data from now on: this mode
        started = time.perf_counter()
        try:
            section = importlib.import_module(STAGES[name]).run(context)
        except Exception as error:  # a failed stage is reported, the others still run
            failures.append(name)
            section = f"**Stage failed:** `{type(error).__name__}: {error}`\n"
            context.progress(f"FAILED: {error}")
        elapsed = time.perf_counter() - started
        write_text_atomic(context.directory / "section.md",
                          f"## {name}\n\n_{mode} mode, {elapsed:.1f} s wall time_\n\n{section}\n")
        _record_mode(context.directory, mode, complete=name not in failures)
        context.progress(f"done in {elapsed:.1f} s")
    _write_summary(results)  # the parent rewrites it after the last stage
    return 1 if failures else 0


def _run_each_in_a_child(chosen: list[str], args, results: Path) -> int:
    """Every stage in its own Python process: a crash stays in its stage, and libraries that
    cannot share a process (Debian's LIGGGHTS links VTK 9.1, pyvista brings VTK 9.7) never
    meet. The stages' folders are locked for the whole run first (one run at a time per
    stage: a second ``./Allrun`` of a stage being run is refused before anything starts)."""
    locks = [hold_folder(_claim(results / name, "section.md")) for name in chosen]
    failures = []
    for name in chosen:
        command = [sys.executable, "-m", "stages.allrun", "--in-process", "--results",
                   str(results), name] + (["--full"] if args.full else [])
        if subprocess.run(command).returncode != 0:
            failures.append(name)
            section = results / name / "section.md"
            if not section.exists() or "Stage failed" not in section.read_text():
                write_text_atomic(section, f"## {name}\n\n**Stage failed:** the stage's "
                                           "process ended abnormally (see the console).\n")
    _write_summary(results)
    for lock in locks:
        lock.close()
    print(f"summary: {results / 'summary.md'}"
          + (f"; failed: {', '.join(failures)}" if failures else ""))
    return 1 if failures else 0


def _claim(folder: Path, own_file: str) -> Path:
    """The results folder or a stage's folder: the project's (stamped; one with the driver's
    ``own_file`` from before the stamps is adopted), kept as it is (other stages' sections and
    resumable data stay); a user's non-empty folder is refused (exit 2)."""
    adopt_folder(folder, lambda path: (path / own_file).is_file())
    return claim_folder(folder, keep=True)


#: Written by the driver into each stage's folder: the mode its data were (or are being) made in.
MODE_FILE = "mode.json"
_CLAIM = re.compile(r"^_(quick|full) mode([^\n]*)_$", re.MULTILINE)


def _record_mode(directory: Path, mode: str, *, complete: bool) -> None:
    write_json_atomic(directory / MODE_FILE, {"mode": mode, "complete": complete})


def checked_section(directory: Path) -> str | None:
    """A stage's section for the summary, its mode claim checked against the mode the driver
    recorded for the stage's data (:data:`MODE_FILE`): a section never claims a mode its data
    were not made in. Without a record, or when the record disagrees (another mode's run
    started and did not finish), the claim is replaced by a warning."""
    section = directory / "section.md"
    if not section.exists():
        return None
    text = section.read_text()
    claim = _CLAIM.search(text)
    try:
        recorded = json.loads((directory / MODE_FILE).read_text())
        mode, complete = recorded["mode"], bool(recorded["complete"])
    except (OSError, ValueError, KeyError, TypeError):
        mode, complete = None, False
    if claim is None:
        return text  # no claim (e.g. a crashed stage's note)
    if mode == claim.group(1) and complete:
        return text
    if mode is None:
        warning = "**Mode not recorded:** the mode of these data is unknown (rerun the stage)"
    elif mode != claim.group(1):
        warning = (f"**Mode mismatch:** this section was written in {claim.group(1)} mode, but "
                   f"a {mode}-mode run {'replaced' if complete else 'started on'} the "
                   f"stage's data since (rerun the stage)")
    else:
        warning = (f"**Incomplete:** a {mode}-mode run of this stage did not finish; its data "
                   f"may mix two runs (rerun the stage)")
    return text[:claim.start()] + f"{warning}. _(Section text of a {claim.group(1)}-mode " \
        f"run{claim.group(2)}.)_" + text[claim.end():]


def _write_summary(results: Path) -> None:
    """Every stage's latest section (also those from earlier runs) in stage order: the report
    (``index.html``) whole, the plain summary (``summary.md``) short, with CSV tables."""
    sections = []
    for name in STAGES:
        section = checked_section(results / name)
        if section is not None:
            sections.append((name, section))
    report.write_report(results, sections)
    report.plain_summary(results, sections)


if __name__ == "__main__":
    sys.exit(main())
