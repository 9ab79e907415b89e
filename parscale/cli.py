"""``python -m parscale``: run a case, and the sub-commands that other modules add.

    python -m parscale run CASE [--output DIR] [--integrator NAME] [--scheme NAME] [--quiet]
    python -m parscale recommend ...      (parscale.recommend, where installed)

CASE is a native case file (``.toml`` / ``.json``, see :mod:`parscale.case`) or a ParScale-PUBLIC
case folder (recognised by its ``in.file``, see :mod:`parscale.parscale_public`).

Native output (default folder ``./<case name>_output``):

* ``result.json``: the validated case echoed in the file schema, the source, the profiles at the
  output times, the series of the volume-averaged, surface and centre temperatures, the heat
  balance and the run's cost;
* ``profiles.csv``: ``time_s, particle, node, radius_m, temperature_K``;
* ``series.csv``: ``time_s, particle, mean_temperature_K, surface_temperature_K,
  centre_temperature_K``.

ParScale output (default: into the case folder, as ParScale does): one folder per output time
holding ``heat.json`` in the input's shape (see :func:`parscale.parscale_public.write_results`).

Result sets are written completely or not at all (staged beside the target, moved into place
at the end: :mod:`parscale.output`); an earlier result is replaced only with ``--overwrite``, a
folder parscale did not write is never replaced.

Exit codes: 0 done; 2 refused input (``error: <field>: <message>`` on stderr, before anything
is solved, nothing written); 1 the solver failed (an integrator past its stability limit,
divergence; nothing written); 130 interrupted (Ctrl-C: the last checkpoint is kept, a rerun of
the same command continues from it). Progress goes to stdout every 10 % of the end time.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from parscale import jsonfast, parscale_public
from parscale.case import Case, simulate
from parscale.errors import DivergenceError, InputError, StabilityError
from parscale.grid import SCHEMES
from parscale.integrators import INTEGRATORS
from parscale.output import ResultSet
from pyutils.cli import describe_os_error
from pyutils.io import _to_json

EXIT_INPUT = 2
EXIT_RUN = 1
EXIT_INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m parscale", allow_abbrev=False,
                                     description="Intra-particle heat conduction for many "
                                                 "particles (ParScale's job, in Python).")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    run = commands.add_parser("run", help="run a native case file or a ParScale case folder",
                              allow_abbrev=False)
    run.add_argument("case", metavar="CASE", help="case file (.toml/.json) or ParScale folder "
                                                  "(with in.file)")
    run.add_argument("--output", "-o", metavar="DIR",
                     help="output folder (native: ./<case>_output; ParScale: the case folder)")
    run.add_argument("--integrator", choices=INTEGRATORS,
                     help="override the case's integrator")
    run.add_argument("--scheme", choices=SCHEMES, help="override the case's radial scheme")
    run.add_argument("--input", metavar="NAME", default=None,
                     help="the ParScale input file in CASE (default: in.file, or the folder's "
                          "one in.* file: ParScale reads any name from stdin)")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    run.add_argument("--restart", action="store_true",
                     help="ignore a checkpoint left by an interrupted run of this case "
                          "(default: continue from it)")
    run.add_argument("--overwrite", action="store_true",
                     help="replace an earlier parscale result at the output (never anything "
                          "parscale did not write)")
    run.add_argument("--extras", action="store_true",
                     help="ParScale folders: also write <eq>Flux.json per time folder and "
                          "parscale_case.json (the native case the folder was mapped onto)")
    run.set_defaults(handler=_run)
    # listed for --help only: main() hands 'recommend ...' to parscale.recommend unparsed
    commands.add_parser("recommend", add_help=False, allow_abbrev=False,
                        help="cheapest model and node count for an error target "
                             "(parscale.recommend)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "recommend":
        return _recommend(argv[1:])
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse: bad usage (2) or --help (0)
        return int(exit_.code or 0)
    try:
        return args.handler(args)
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INPUT
    except (StabilityError, DivergenceError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_RUN
    except OSError as error:  # the machine (a full disk, a read-only folder), not the case
        result_set = getattr(args, "result_set", None)
        if result_set is not None:  # the partial set would keep the disk full
            try:
                result_set.discard()
            except OSError:
                pass
        where = None if result_set is None else result_set.target
        print(f"error: {describe_os_error(error, where)}; nothing was written",
              file=sys.stderr)
        return EXIT_RUN
    except KeyboardInterrupt:
        kept = getattr(args, "checkpoint_path", None)
        where = (f"; checkpoint kept at {kept}, rerun the same command to continue"
                 if kept is not None and Path(kept).is_file() else "; nothing was written")
        print(f"interrupted{where}", file=sys.stderr)
        return EXIT_INTERRUPTED


# ---------------------------------------------------------------------- run
def _progress(quiet: bool):
    if quiet:
        return None

    def report(time: float, end_time: float, wall: float) -> None:
        print(f"progress: {100 * time / end_time:3.0f} %  t = {time:.6g} of {end_time:.6g} s  "
              f"({wall:.2f} s wall)", flush=True)

    return report


def _run(args: argparse.Namespace) -> int:
    started = _time.perf_counter()
    path = Path(args.case)
    overrides = {key: value for key, value in (("integrator", args.integrator),
                                               ("scheme", args.scheme)) if value is not None}
    if args.output is not None and Path(args.output).exists() \
            and not Path(args.output).is_dir():
        raise InputError("--output", f"{args.output} is a file; allowed: a folder (new, empty, "
                                     f"or an earlier parscale result with --overwrite)")
    if args.input is not None and not parscale_public.is_parscale_case(path, args.input):
        raise InputError("--input", f"{path / args.input} is not a file: give the name of "
                                    f"the ParScale input file in {path}")
    if parscale_public.is_parscale_case(path, args.input):
        parscale_case = parscale_public.load(path, input_name=args.input, **overrides)
        for note in parscale_case.notes:
            print(f"note: {note}", file=sys.stderr)
        case = parscale_case.case
        _announce(case, f"ParScale case {parscale_case.folder}", args.quiet)
        writer = parscale_public.ParScaleWriter(parscale_case, args.output,
                                                overwrite=args.overwrite, extras=args.extras)
        result_set, output = writer.result_set, writer.target
        args.result_set = result_set
        writer.check()
        resume = _resume(result_set, args)
        writer.begin(resume=resume)
        result = _simulate(simulate, case, args, result_set, step_to_outputs=True,
                           on_output=writer.write, keep_profiles=False)
        begin = _time.perf_counter()
        written = writer.finish(result)
    else:
        if path.is_dir():
            raise InputError("case", f"{path} is a folder without {parscale_public.IN_FILE}: "
                                     f"not a ParScale case; allowed: a .toml/.json case file or a "
                                     f"ParScale folder")
        case = Case.load(path)
        if overrides:
            case = case.replace(**overrides)
        _announce(case, str(path), args.quiet)
        output = Path(args.output) if args.output else Path(f"{path.stem}_output")
        result_set = ResultSet(output, overwrite=args.overwrite)
        args.result_set = result_set
        result_set.check()
        resume = _resume(result_set, args)
        result_set.begin(resume=resume)
        writer = NativeWriter(result_set.staging, case, source=path)
        if resume:  # rows of output times after the checkpoint are written again
            _trim_to_checkpoint(result_set)
        else:
            NativeWriter.truncate(result_set.staging, 0)
        result = _simulate(simulate, case, args, result_set, on_output=writer.write,
                           keep_profiles=False)
        begin = _time.perf_counter()
        written = writer.finish(result)
        (result_set.staging / NativeWriter.OFFSETS).unlink(missing_ok=True)
        result_set.commit([item.name for item in written], {"writer": "parscale",
                                                            "source": str(path)})
        written = [output / item.name for item in written]
    if not args.quiet:
        print(f"done: {result.steps} steps, solve {result.wall_time:.3f} s (of which streaming "
              f"output {writer.seconds:.3f} s), write "
              f"{_time.perf_counter() - begin:.3f} s, total {_time.perf_counter() - started:.3f}"
              f" s; wrote {len(written)} entries under {output}")
    return 0


def _resume(result_set, args: argparse.Namespace) -> bool:
    """Whether to continue from the checkpoint an interrupted run left in the staging folder."""
    args.checkpoint_path = result_set.checkpoint
    if result_set.has_checkpoint() and not args.restart:
        if not args.quiet:
            print(f"continuing from checkpoint {result_set.checkpoint} (use --restart to start "
                  f"over)")
        return True
    return False


def _trim_to_checkpoint(result_set) -> None:
    """Cut the streamed files back to the output times the checkpoint has (a kill between an
    output's rows and its checkpoint would otherwise repeat them): the writer records the
    files' sizes after each output time in :data:`NativeWriter.OFFSETS`."""
    path = result_set.checkpoint
    try:
        with np.load(path, allow_pickle=False) as stored:
            done = int(stored["output_count"]) if "output_count" in stored.files else 0
    except Exception as error:  # noqa: BLE001 - any damage
        raise InputError("checkpoint", f"{path} is damaged ({type(error).__name__}: "
                                       f"{str(error)[:120]}); delete it (or rerun with "
                                       f"--restart) to start the run over") from None
    NativeWriter.truncate(result_set.staging, done)


def _simulate(simulate, case, args, result_set, **options):
    try:
        return simulate(case, progress=_progress(args.quiet), checkpoint=result_set.checkpoint,
                        **options)
    except (InputError, StabilityError, DivergenceError):
        result_set.discard()  # nothing written: no partial set, no checkpoint of a failed run
        raise


CHECKPOINT = ".parscale_checkpoint.npz"


def _announce(case, source: str, quiet: bool) -> None:
    if not quiet:
        print(f"parscale run: {source}: {case.count} particle(s), {case.nodes} nodes "
              f"({case.scheme}), {case.integrator} dt = {case.time_step:g} s, "
              f"end {case.end_time:g} s", flush=True)


class NativeWriter:
    """A native run's files, streamed into ``folder`` (the staging folder of its result set):

    * ``profiles.npy`` (output times x nodes x particles, K) and ``surface.npy`` (output times
      x particles, surface heat rate into the particle, W): numpy's format, appended slab by
      slab as the solve reaches each output time (exact; memory does not grow with the number
      of output times; ``np.load(path, mmap_mode="r")`` reads any part);
    * the same as text, ``profiles.csv`` (``time_s, particle, node, radius_m, temperature_K``)
      and ``surface.csv`` (``time_s, particle, surface_heat_rate_W``), where the profiles hold
      at most :data:`CSV_VALUES` values (text costs ~50 ns per number: 1e5 particles x 10 nodes
      x 200 output times would take longer to write than to solve);
    * ``series.csv`` and ``result.json`` (the case echoed, the series, the heat balance, which
      files hold the profiles) at the end.

    Numbers in text are ``'%.15g'`` (:mod:`parscale.jsonfast`, compiled).
    """

    CSV_VALUES = 10_000_000
    OFFSETS = ".parscale_offsets"  # per output time: index, size of profiles.csv, surface.csv
    STREAMED = ("profiles.npy", "surface.npy", "profiles.csv", "surface.csv")

    def __init__(self, folder: str | Path, case, source: str | Path | None = None):
        self.folder, self.case, self.source = Path(folder), case, source
        self._radius = None
        self.csv = case.count * case.nodes * len(case.output_times) <= self.CSV_VALUES
        self.seconds = 0.0  # spent writing during the solve

    def _append_npy(self, name: str, shape: tuple, slab: np.ndarray) -> None:
        path = self.folder / name
        fresh = not path.exists()
        with open(path, "ab") as stream:
            if fresh:
                np.lib.format.write_array_header_1_0(stream, {
                    "descr": np.lib.format.dtype_to_descr(np.dtype(float)),
                    "fortran_order": False, "shape": shape})
            np.ascontiguousarray(slab, dtype=float).tofile(stream)

    @classmethod
    def truncate(cls, folder: Path, outputs: int) -> None:
        """Keep the streamed rows of the first ``outputs`` output times only."""
        sizes = [0, 0]
        offsets = folder / cls.OFFSETS
        if offsets.exists() and outputs > 0:
            for line in offsets.read_text().splitlines():
                index, *values = line.split()
                if int(index) == outputs - 1:
                    sizes = [int(v) for v in values]
        for name, size in zip(cls.STREAMED, sizes):
            path = folder / name
            if path.exists():
                if size == 0 or outputs == 0:
                    path.unlink()
                else:
                    os.truncate(path, size)

    def _append(self, name: str, header: str, rows) -> None:
        path = self.folder / name
        fresh = not path.exists()
        with open(path, "ab") as stream:
            if fresh:
                stream.write(header.encode())
            stream.write(jsonfast.csv_rows(rows))

    def write(self, index: int, time: float, solver) -> None:
        begin = _time.perf_counter()
        case = self.case
        temperature = solver.temperature  # nodes (1: lumped) x particles
        nodes, count = temperature.shape
        outputs = len(case.output_times)
        rate = np.broadcast_to(solver.surface_heat_rate
                               + np.asarray(case.surface_data()["heat_rate"]), (count,))
        self._append_npy("profiles.npy", (outputs, nodes, count), temperature)
        self._append_npy("surface.npy", (outputs, count), rate)
        if self.csv:
            if self._radius is None:
                self._radius = (np.asarray(solver.node_radius)[:, None]
                                * case.radius[None, :]).ravel()
            rows = np.empty((nodes * count, 5))
            rows[:, 0] = time
            rows[:, 1] = np.tile(np.arange(count), nodes)
            rows[:, 2] = np.repeat(np.arange(nodes), count)
            rows[:, 3] = self._radius
            rows[:, 4] = temperature.ravel()
            self._append("profiles.csv", "time_s,particle,node,radius_m,temperature_K\n", rows)
            surface = np.empty((count, 3))
            surface[:, 0] = time
            surface[:, 1] = np.arange(count)
            surface[:, 2] = rate
            self._append("surface.csv", "time_s,particle,surface_heat_rate_W\n", surface)
        sizes = " ".join(str((self.folder / name).stat().st_size
                             if (self.folder / name).exists() else 0) for name in self.STREAMED)
        with open(self.folder / self.OFFSETS, "a") as stream:
            stream.write(f"{index} {sizes}\n")
        self.seconds += _time.perf_counter() - begin

    def finish(self, result) -> list[Path]:
        case, count = self.case, self.case.count
        samples = len(result.series_time)
        series = np.empty((samples * count, 5))
        series[:, 0] = np.repeat(result.series_time, count)
        series[:, 1] = np.tile(np.arange(count), samples)
        series[:, 2] = result.mean_temperature.ravel()
        series[:, 3] = result.surface_temperature.ravel()
        series[:, 4] = result.centre_temperature.ravel()
        with open(self.folder / "series.csv", "wb") as stream:
            stream.write(b"time_s,particle,mean_temperature_K,surface_temperature_K,"
                         b"centre_temperature_K\n")
            stream.write(jsonfast.csv_rows(series))
        document = {
            "source": None if self.source is None else str(self.source),
            "case": case.to_dict(),
            "units": {"time": "s", "temperature": "K", "radius": "m", "heat": "J",
                      "heat_rate": "W"},
            "node_radius_fraction": result.node_radius,
            "profiles": {"times": result.output_times, "file": "profiles.npy",
                         "layout": "times x nodes x particles",
                         "csv": "profiles.csv" if self.csv else None,
                         "csv_columns": ["time_s", "particle", "node", "radius_m",
                                         "temperature_K"]},
            "surface_heat_rate": {"times": result.output_times, "file": "surface.npy",
                                  "layout": "times x particles",
                                  "csv": "surface.csv" if self.csv else None,
                                  "csv_columns": ["time_s", "particle", "surface_heat_rate_W"]},
            "series": {"times": result.series_time, "layout": "times x particles",
                       "file": "series.csv"},
            "heat_balance": {"stored_heat_change": result.stored_heat_change,
                             "boundary_heat": result.boundary_heat,
                             "max_abs_difference": float(np.max(np.abs(
                                 result.stored_heat_change - result.boundary_heat)))},
            "run": {"steps": result.steps, "wall_time_s": result.wall_time},
        }
        if count <= 1000:  # small runs: the series in the JSON too, as before
            document["series"].update(mean_temperature=result.mean_temperature,
                                      surface_temperature=result.surface_temperature,
                                      centre_temperature=result.centre_temperature)
        # a plain file in the private staging folder (the set is committed as a whole): the
        # umask's mode, not mkstemp's 0600
        with open(self.folder / "result.json", "w") as stream:
            json.dump(document, stream, indent=1 if count <= 1000 else None, default=_to_json)
            stream.write("\n")
        names = ["profiles.npy", "surface.npy", "series.csv", "result.json"]
        return [self.folder / name for name in names + (["profiles.csv", "surface.csv"]
                                                        if self.csv else [])]


# ---------------------------------------------------------------------- recommend
def _recommend(arguments: list[str]) -> int:
    """Hand over to ``parscale.recommend.main(arguments)`` where that module exists."""
    if importlib.util.find_spec("parscale.recommend") is None:
        print("recommend: not available (parscale.recommend is not installed)", file=sys.stderr)
        return 1
    module = importlib.import_module("parscale.recommend")
    entry = getattr(module, "main", None)
    if not callable(entry):
        print("recommend: not available (parscale.recommend has no main)", file=sys.stderr)
        return 1
    try:
        code = entry(arguments)
    except SystemExit as exit_:  # its own argparse: bad usage or --help
        code = exit_.code
    return code if isinstance(code, int) else 0
