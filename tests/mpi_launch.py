"""Run a test script under mpirun and return the JSON it prints on its ``RESULT `` line."""
import json
import os
import subprocess
import sys
from pathlib import Path

# a parent that already initialised MPI (another test in this process) leaves these variables,
# which make a child mpirun think it runs inside that job
_MPI_ENVIRONMENT = ("OMPI_", "PMIX_", "PMI_", "OPAL_", "PRTE_")


def run_mpi_script(ranks: int, script: Path, *arguments, timeout: int = 180) -> dict:
    command = ["mpirun", "--oversubscribe", "-np", str(ranks), sys.executable, str(script)]
    command += [str(argument) for argument in arguments]
    if os.geteuid() == 0:
        command.insert(1, "--allow-run-as-root")
    environment = {key: value for key, value in os.environ.items()
                   if not key.startswith(_MPI_ENVIRONMENT)}
    done = subprocess.run(["timeout", str(timeout)] + command, capture_output=True, text=True,
                          env=environment)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-2000:] + done.stderr[-2000:]
    return json.loads(lines[0][len("RESULT "):])
