#!/usr/bin/env python3
"""Ship finished sweep points as reference runs: a maintenance step, run by hand once per batch.

    python tools/ship_reference_runs.py SWEEPS --commit SHA --command "python -m coupling.sweep ..."
        [--grid NAME ...]

``SWEEPS`` holds one folder per grid (``SWEEPS/<grid>/points/*.json``, as ``python -m
coupling.sweep GRID --out SWEEPS/<grid>`` writes them). Each finished point of a grid the paper
figures use (``stages.paper_bed.paper_grids()``, or the ``--grid`` named) is copied into
``coupling/reference_runs/<grid>/points/``; ``provenance.json`` lists the batch (the commit
and command that ran it and the keys it added), so points of earlier batches keep theirs; a
point whose trajectory is still running ships its checkpoint (``in_progress/<key>.npz``)
so full mode resumes it. Points already shipped are never overwritten.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages

from coupling.sweep import GRIDS, load_grid  # noqa: E402
from pyutils.io import write_json_atomic  # noqa: E402
from stages.paper_bed import REFERENCE_RUNS, _members, paper_grids, point_cpu  # noqa: E402


def ship(sweeps: Path, *, commit: str, command: str,
         grids: tuple[str, ...] | None = None) -> None:
    """Copy finished sweep points from ``sweeps/<grid>/points`` into the reference runs with a
    provenance file (used once per batch of reference runs, by hand). Points already shipped
    are kept as they are; the provenance lists each batch (commit, command, the keys it
    added), so points of earlier batches keep theirs."""
    for name in grids or paper_grids():
        source = sweeps / name / "points"
        if not source.is_dir():
            continue
        points = load_grid(GRIDS / f"{name}.toml")[1]
        keys = {point.key for point in points}
        members = _members(points)
        target = REFERENCE_RUNS / name / "points"
        target.mkdir(parents=True, exist_ok=True)
        provenance_path = REFERENCE_RUNS / name / "provenance.json"
        provenance = json.loads(provenance_path.read_text()) if provenance_path.is_file() \
            else {}
        batches = provenance.get("batches")
        if batches is None and provenance:  # a provenance file from before the batches
            batches = [{"commit": provenance["commit"], "command": provenance["command"],
                        "points": sorted(path.stem for path in target.glob("*.json"))}]
        batches = batches or []
        added = []
        for path in sorted(source.glob("*.json")):
            if path.stem not in keys or (target / path.name).exists():
                continue  # a point of an earlier version of the grid, or shipped already
            stored = json.loads(path.read_text())
            result = stored["result"]
            # points of the first sweeps (before the one sampling pipeline) name the
            # midpoint-rule flux differently; their conductive_flux is region B's already
            if "conductive_midpoint_flux" in result:
                result["conductive_flux_midpoint"] = result.pop("conductive_midpoint_flux")
                result.setdefault("contact_rule", "both_in_region")
            write_json_atomic(target / path.name, stored)
            added.append(path.stem)
        if added:
            batches.append({"commit": commit, "command": command, "points": added})
        progress = REFERENCE_RUNS / name / "in_progress"
        shutil.rmtree(progress, ignore_errors=True)  # the project's own folder, rewritten
        for path in sorted((sweeps / name / "runs").glob("*/checkpoint.npz")):
            if any(not (target / f"{key}.json").exists()
                   for key in members.get(path.parent.name, [])):
                progress.mkdir(exist_ok=True)
                shutil.copyfile(path, progress / f"{path.parent.name}.npz")
        shipped = sorted(target.glob("*.json"))
        cpu = sum(point_cpu(json.loads(path.read_text())["result"]) for path in shipped)
        write_json_atomic(provenance_path, {
            "grid": f"coupling/grids/{name}.toml", "points": len(shipped), "of": len(keys),
            "cpu_s": cpu, "batches": batches,
            "machine": "2 cores, shared with other jobs (wall times are not comparable)"})


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("sweeps", type=Path, metavar="SWEEPS")
    parser.add_argument("--commit", required=True, help="the commit the points ran at")
    parser.add_argument("--command", required=True, help="the command that ran them")
    parser.add_argument("--grid", action="append", default=None, metavar="NAME",
                        help="ship only this grid (repeatable; default: every paper grid)")
    args = parser.parse_args(argv)
    if not args.sweeps.is_dir():
        parser.error(f"SWEEPS: {args.sweeps} is not a folder")
    unknown = [name for name in args.grid or [] if not (GRIDS / f"{name}.toml").is_file()]
    if unknown:
        parser.error(f"--grid: no coupling/grids/<name>.toml for {', '.join(unknown)}")
    ship(args.sweeps, commit=args.commit, command=args.command,
         grids=tuple(args.grid) if args.grid else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
