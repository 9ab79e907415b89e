"""``python -m coupling run CASE_DIR [--input SCRIPT]``: a LIGGGHTS + ParScale case folder.

CASE_DIR holds the LIGGGHTS script (``in.liggghts`` or ``--input``) with ``fix ... couple/pascal``
and ParScale's ``pascal/`` folder (``in.pascal`` with ``coupling liggghts``, ``settings/``,
``0/``); see :mod:`coupling.pascal_case` and :mod:`coupling.deck`. Output (default: into
``pascal/``, as ParScale): a folder per output time, named as ParScale names it
(``%.6f``: ``0.020000``), with heat.json, heatAv.json, heatFlux.json and particles.vtu, plus
``coupling_summary.json`` (written last: the run completed) and
LIGGGHTS' logs. The same as the console script ``particlebed run``.

``--ranks N`` runs LIGGGHTS on N MPI ranks (``mpirun``); rank 0 holds the profiles
(:class:`coupling.deck.CoupledDeck` with ``comm``).

The command supervises the run: the case runs in a worker process (``mpirun -np N`` of this
command with ``--worker``), because LIGGGHTS ends the process (exit()) on an ERROR during a
run. When the worker dies that way, this process reads LIGGGHTS' ERROR line from
``log.screen`` and the script command it was executing (the worker records it), prints
``error: SCRIPT:LINE: ERROR: ... (at: COMMAND)``, and marks the output set ``failed`` in
``coupling_status.json`` (no summary is written: the time folders already there are not a
result).

Exit codes: 0 done; 2 bad input, named (file, line, field) on stderr, a LIGGGHTS ERROR in the
script found by its pre-flight (before anything runs), or a LIGGGHTS ERROR in a command of the
script after the pre-flight; 1 the run stopped (a solver diverged, an exchange failed mid-run,
LIGGGHTS stopped inside a ``run``, e.g. lost atoms: no summary is written); 130 interrupted
(the convention of :mod:`pyutils.cli`).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

from pyutils.cli import EXIT_FAILED as EXIT_RUN
from pyutils.cli import EXIT_REFUSED as EXIT_INPUT
from parscale.integrators import one_step_integrators
from coupling.options import DEFAULT_INTEGRATOR
from pyutils import machine
from pyutils.cli import Terminated, describe_os_error, main_wrapper


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m coupling", allow_abbrev=False,
                                     description="Radial particle temperature profiles in a "
                                                 "LIGGGHTS simulation (ParScale's coupling)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    run = commands.add_parser("run", allow_abbrev=False, help="run a LIGGGHTS + pascal/ case folder")
    run.add_argument("case", metavar="CASE_DIR")
    run.add_argument("--input", "-i", default="in.liggghts", metavar="SCRIPT",
                     help="the LIGGGHTS script in CASE_DIR (default in.liggghts)")
    run.add_argument("--output", "-o", metavar="DIR", help="output folder (default "
                                                           "CASE_DIR/pascal)")
    run.add_argument("--force", action="store_true",
                     help="replace this command's own earlier output there (only what its "
                          "coupling_outputs.json lists; never the user's files)")
    run.add_argument("--var", nargs=2, action="append", default=[], metavar=("NAME", "VALUE"),
                     help="set a LIGGGHTS index variable before the script (repeatable)")
    run.add_argument("--integrator", choices=one_step_integrators(), default=None,
                     help="one of parscale's one-step integrators (default: the "
                          "coupling's one, coupling.options.DEFAULT_INTEGRATOR = "
                          f"{DEFAULT_INTEGRATOR})")
    run.add_argument("--scheme", default="compact4")
    run.add_argument("--fluid", metavar="FLUID.toml", default=None,
                     help="a fluid model in place of pascal/'s alpha and T_f: a TOML file "
                          "with a [fluid] table, model = \"column\" (the 1-D fluid over the "
                          "script's box, two-way: it warms with what the particles give it; "
                          "coupling.fluid.read_fluid) or \"constant\"")
    run.add_argument("--no-vtk", action="store_true", help="no particles.vtu per output")
    run.add_argument("--inside", action="store_true",
                     help="every exchange inside LIGGGHTS' call (default, serial: a quiet "
                          "step's exchange runs beside LIGGGHTS' next step, the same numbers)")
    run.add_argument("--ranks", type=_ranks, default=1, metavar="N",
                     help="MPI ranks of LIGGGHTS (mpirun -np N; default 1)")
    run.add_argument("--oversubscribe", action="store_true",
                     help="allow more --ranks than this machine's cores (they share cores)")
    run.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    return parser


def _ranks(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"--ranks {text!r}: allowed an integer in [1, 1024]")
    return value


#: a parent MPI job's variables would make the worker's mpirun think it runs inside that job
_MPI_ENVIRONMENT = ("OMPI_", "PMIX_", "PMI_", "HYDRA_", "OPAL_", "PRTE_")


def _under_mpi() -> bool:
    """Started as one of several ranks (a process that merely initialised MPI, e.g. a test
    that loaded LIGGGHTS, leaves a world size of 1 in the environment of its children)."""
    for key in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE"):
        try:
            if int(os.environ.get(key, "1")) > 1:
                return True
        except ValueError:
            pass
    return False


@main_wrapper("python -m coupling")
def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    arguments = _parser().parse_args(argv)
    if arguments.worker:
        return _work(arguments)
    if _under_mpi():
        print("error: run it without mpirun and give the ranks with --ranks N (the command "
              "starts mpirun itself)", file=sys.stderr)
        return EXIT_INPUT
    cores = machine.cores()
    if arguments.ranks > cores and not arguments.oversubscribe:
        print(f"error: --ranks {arguments.ranks} is more than this machine's {cores} cores "
              f"(ranks would share cores and the load could take the machine down); give at "
              f"most {cores}, or --oversubscribe to share them knowingly", file=sys.stderr)
        return EXIT_INPUT
    if arguments.fluid is not None:  # a bad fluid file is refused before anything runs
        from coupling.fluid import read_fluid
        from pyutils.validation import ValidationError
        try:
            read_fluid(arguments.fluid)
        except (ValidationError, OSError) as error:
            print(f"error: --fluid {arguments.fluid}: {error}", file=sys.stderr)
            return EXIT_INPUT
    return _supervise(arguments, argv)


def _output_folder(arguments) -> Path:
    from coupling import pascal_case as pc
    return Path(arguments.output) if arguments.output else Path(arguments.case) / pc.PASCAL


def _supervise(arguments, argv: list[str]) -> int:
    """Run the worker (under mpirun for --ranks > 1) and explain a death by LIGGGHTS."""
    from pyutils.io import exclusive
    from coupling.deck import output_in_case
    output = _output_folder(arguments)
    inside = output_in_case(output, Path(arguments.case) / arguments.input)
    if output.is_dir():  # another run writing there: refused before anything starts
        with exclusive(output, inside=inside):  # (the worker takes the lock for the run)
            pass
    command = [sys.executable, "-m", "coupling", *argv, "--worker"]
    if arguments.ranks > 1:
        if shutil.which("mpirun") is None:
            print("error: --ranks: mpirun is not on PATH (Debian package openmpi-bin)",
                  file=sys.stderr)
            return EXIT_INPUT
        command = ["mpirun", "--quiet", "--oversubscribe", "--bind-to", "none", "-np",
                   str(arguments.ranks), *command]
        if os.geteuid() == 0:
            command.insert(1, "--allow-run-as-root")
    environment = {key: value for key, value in os.environ.items()
                   if not key.startswith(_MPI_ENVIRONMENT)}
    # its own session: a signal to the supervisor (Ctrl-C, SIGTERM) is forwarded to the
    # worker's whole tree (mpirun and its ranks), never left running behind it
    limit = _memory_limit(arguments.ranks)
    worker = subprocess.Popen(command, env=environment, start_new_session=True,
                              preexec_fn=lambda: _limit_memory(limit), stderr=subprocess.PIPE)
    relay = threading.Thread(target=relay_stderr, args=(worker.stderr, sys.stderr),
                             daemon=True)
    relay.start()
    from coupling.deck import PROGRESS, write_status
    try:
        code = worker.wait()
        relay.join(timeout=10.0)
    except KeyboardInterrupt as interrupt:  # SIGINT, or SIGTERM (pyutils.cli.Terminated)
        _stop_tree(worker, signal.SIGTERM if isinstance(interrupt, Terminated)
                   else signal.SIGINT)
        _mark_interrupted(output, inside)
        raise
    if code == 0:
        return 0
    from pyutils.io import FolderBusy, exclusive
    if _status(output) != "running":  # the worker said what happened (or never started a run)
        return code if code in (EXIT_RUN, EXIT_INPUT, 130, 143) else EXIT_RUN
    try:
        with exclusive(output, inside=inside):  # "running", unlocked: the worker died in it
            message, inside_run = _liggghts_death(output, output / PROGRESS, arguments.input,
                                                  code, limit)
            write_status(output, "failed", message)
    except FolderBusy:  # "running" is another run's (it took the folder first): not ours
        return code if code in (EXIT_RUN, EXIT_INPUT, 130, 143) else EXIT_RUN
    print(f"error: {message}; the output in {output} is incomplete (coupling_status.json: "
          f"failed, no coupling_summary.json)", file=sys.stderr)
    return EXIT_RUN if inside_run else EXIT_INPUT


#: the most lines a block between dashed lines is held back to see if it is Open MPI's
#: MPI_ABORT notice (7 lines with its dashes)
NOTICE_LINES = 20


def relay_stderr(source, target) -> None:
    """Copy the worker's stderr to ``target`` line by line, as it comes, less Open MPI's
    MPI_ABORT notice (a block between lines of dashes: "MPI_ABORT was invoked on rank 0 ...
    NOTE: invoking MPI_ABORT causes Open MPI to kill all MPI processes ..."), which LIGGGHTS'
    error->one leaves before the supervisor's own one-line explanation of the same death."""
    held: list[bytes] = []
    for line in iter(source.readline, b""):
        dashes = line.strip().startswith(b"-----") and not line.strip().strip(b"-")
        if held:
            held.append(line)
            if dashes:  # the block is closed: drop it if it is the abort notice
                if not any(b"MPI_ABORT was invoked" in item for item in held):
                    _write(target, b"".join(held))
                held = []
            elif len(held) > NOTICE_LINES:  # longer than Open MPI's notice: not one, pass on
                _write(target, b"".join(held))
                held = []
            continue
        if dashes:
            held = [line]
            continue
        _write(target, line)
    if held:
        _write(target, b"".join(held))
    source.close()


def _write(target, data: bytes) -> None:
    """``data`` to ``target``; a target that cannot take it (closed, a full disk) is skipped,
    so that the relay keeps draining the pipe and the worker never blocks on its stderr."""
    try:
        stream = getattr(target, "buffer", None)
        if stream is not None:
            target.flush()
            stream.write(data)
            stream.flush()
        else:
            target.write(data.decode(errors="replace"))
            target.flush()
    except (OSError, ValueError):
        pass


#: the share of this machine's memory a run's processes may address together
MEMORY_SHARE = 0.9


def _memory_limit(ranks: int) -> int | None:
    """Bytes each worker process may address (RLIMIT_AS): MEMORY_SHARE of the machine's memory
    over the ranks, so that a script that asks for too much (``--var nParticles 1e9`` drove
    LIGGGHTS to 24 GB and the kernel's OOM killer) fails alone instead of taking the machine."""
    usable = min(MEMORY_SHARE * machine.total_memory(), machine.available_memory())
    return int(usable / max(ranks, 1)) if math.isfinite(usable) else None


def _limit_memory(limit: int | None) -> None:
    if limit is not None:
        import resource
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        cap = limit if hard == resource.RLIM_INFINITY else min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))


#: how long a worker has to stop after the forwarded signal before it is killed [s]
STOP_TIMEOUT = 30.0


def _stop_tree(worker: subprocess.Popen, signum: int) -> None:
    """Forward ``signum`` to the worker's process group; kill the group if it lingers."""
    try:
        os.killpg(worker.pid, signum)
        worker.wait(timeout=STOP_TIMEOUT)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(worker.pid, signal.SIGKILL)
        worker.wait()


def _status(output: Path) -> str | None:
    """What ``coupling_status.json`` in ``output`` says (None: no readable status)."""
    from coupling.deck import STATUS
    try:
        return json.loads((output / STATUS).read_text())["status"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _mark_interrupted(output: Path, inside: bool) -> None:
    """A set the stopped worker left ``running`` is ``interrupted`` (its complete time
    folders stay; no summary)."""
    from coupling.deck import write_status
    from pyutils.io import FolderBusy, exclusive
    if _status(output) != "running":
        return
    try:
        with exclusive(output, inside=inside):
            write_status(output, "interrupted", "stopped by a signal before the end; the time "
                                                "folders written before it are complete")
    except (FolderBusy, OSError):
        pass


def _liggghts_death(output: Path, progress_path: Path, script: str, code: int,
                    limit: int | None = None) -> tuple[str, bool]:
    """What ended the worker: LIGGGHTS' ERROR line (log.screen) or a signal, the script line
    and command it was executing, and whether it counts as a failed run (LIGGGHTS stopped
    inside a ``run``, or a signal) rather than a bad command (exit 2)."""
    try:
        progress = json.loads(progress_path.read_text())
    except (OSError, ValueError):
        progress = {}
    try:
        screen = (output / "log.screen").read_text(errors="replace")
    except OSError:
        screen = ""
    line, text = progress.get("line"), progress.get("command") or "?"
    errors = re.findall(r"^(ERROR[^\n]*)$", screen, re.MULTILINE)
    memory = "" if limit is None else (
        f"; each of its processes may address {limit / 2**30:.3g} GiB (the memory available "
        f"at the start, at most {MEMORY_SHARE:.0%} of this machine's, over the ranks), and an "
        f"allocation beyond it (too many particles, say) ends LIGGGHTS so")
    if code < 0 or code >= 128:  # killed (out of memory, a crash): not the script's fault
        signal = -code if code < 0 else code - 128
        error, inside_run = f"the run was killed by signal {signal}{memory}", True
    elif errors:  # without LIGGGHTS' source location
        error = re.sub(r" \([^()]*\.(cpp|h):\d+\)$", "", errors[-1])
        inside_run = text.split()[0] == "run" if text.split() else False
    else:
        error = f"LIGGGHTS ended the run (exit status {code}) without an ERROR line in " \
                f"log.screen{memory}"
        inside_run = True
    where = f"{Path(script).name}:{line}" if line else Path(script).name
    done = progress.get("exchanges")
    after = f", after {done} coupling exchanges" if done else ""
    return f"{where}: {error} (at: {text}{after})", inside_run


def _stop_on_signals(output: Path, rank: int) -> None:
    """In the worker: SIGINT or SIGTERM ends the run at once (LIGGGHTS cannot be stopped in
    the middle of a ``run`` from its callback, where Python sees the signal): the set is
    marked ``interrupted`` (rank 0, only in a folder this run claimed) and the process exits
    130 or 143. The time folders written before are complete (each appears in one rename)."""
    from coupling.deck import MANIFEST, write_status

    def stop(signum, frame):
        if rank == 0 and (output / MANIFEST).is_file():
            try:
                write_status(output, "interrupted",
                             f"stopped by {signal.Signals(signum).name} before the end; the "
                             f"time folders written before it are complete")
            except OSError:
                pass
            print(f"python -m coupling: {signal.Signals(signum).name}: the run stopped; "
                  f"{output / 'coupling_status.json'}: interrupted", file=sys.stderr,
                  flush=True)
        os._exit(130 if signum == signal.SIGINT else 143)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)


def _work(arguments) -> int:
    """The run itself (every rank of an MPI job; rank 0 reports)."""
    comm = None
    if _under_mpi():
        from mpi4py import MPI
        comm = MPI.COMM_WORLD if MPI.COMM_WORLD.Get_size() > 1 else None
    rank = 0 if comm is None else comm.Get_rank()
    _stop_on_signals(_output_folder(arguments), rank)
    from coupling.deck import run_case
    from liggghts.engine import LiggghtsInputError
    from parscale.errors import DivergenceError, InputError

    def say(text):
        if rank == 0:
            print(text, file=sys.stderr, flush=True)

    try:
        fluid = None
        if arguments.fluid is not None:
            from coupling.fluid import read_fluid
            fluid = read_fluid(arguments.fluid)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summary = run_case(arguments.case, arguments.input, output=arguments.output,
                               fluid=fluid,
                               variables=dict(arguments.var), vtk=not arguments.no_vtk,
                               force=arguments.force, progress=say,
                               overlap=not arguments.inside,
                               particles={"scheme": arguments.scheme, **(
                                   {"integrator": arguments.integrator}
                                   if arguments.integrator else {})}, comm=comm)
        for warning in caught:
            say(f"warning: {warning.message}")
    except (InputError, LiggghtsInputError, ValueError) as error:
        say(f"error: {error}")
        return EXIT_INPUT
    except (DivergenceError, RuntimeError) as error:
        say(f"error: the run stopped: {error}")
        return EXIT_RUN
    except OSError as error:  # the machine (a full disk, a read-only folder), not the case
        say(f"error: {describe_os_error(error, _output_folder(arguments))}; "
            f"coupling_status.json: failed")
        return EXIT_RUN
    if rank != 0:
        return 0
    ledger = summary["ledger"]
    if summary.get("replaced"):
        print(f"replaced the earlier run's output: {', '.join(summary['replaced'])}",
              file=sys.stderr)
    print(f"done: {summary['exchanges']} exchanges over {summary['steps']} DEM steps "
          f"({summary['time']:.6g} s), {summary['atoms_final']} atoms, {summary['outputs']} "
          f"output times; heat ledger residual {ledger['relative_residual']:.2e} (relative)")
    fluid = summary.get("fluid_ledger")
    if fluid is not None:
        print(f"fluid: {fluid['change']:.6g} J stored since the start, {fluid['particles']:.6g}"
              f" J from the particles (residual {fluid['residual']:.2e} J)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
