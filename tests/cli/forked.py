"""`python -m MODULE ARGS` as a fresh process forked from one that has imported the heavy libraries already.

A command-line test that starts ``python -m rllib_moeguide.tune --dry-run ...`` spends ~3 s of its ~3.5 s importing
torch, Ray, RLlib and Gymnasium, again for every call. :func:`run_forked` sends the command to a server process (one
per test process, started on first use) that imported those once; the server ``fork``\\ s, and the child runs the
module exactly as ``python -m`` does (``runpy.run_module(..., run_name="__main__", alter_sys=True)``, ``sys.argv`` =
the module and its arguments, the working directory given, stdin from ``/dev/null``, stdout and stderr into files),
then exits with the command's exit code. Each command is its own process: what one changes (loggers, warnings
filters, environment variables, imported modules) the next does not see.

For commands that start no Ray cluster (dry runs, ``--help``, refused arguments, the tools that fit and plot): a
child of a process that imported Ray before ``ray.init`` would work, but sweeps stay in plain subprocesses, as a user
starts them. A command that needs its own environment variables is run with :func:`subprocess.run` too.
"""

from __future__ import annotations

import atexit
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import textwrap

__all__ = ["run_forked"]

_SERVER = textwrap.dedent(r"""
    import json, os, runpy, sys, traceback

    protocol_in, protocol_out = sys.stdin.buffer, os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # what the imports print goes to stderr, not into the protocol
    import numpy, torch, gymnasium, ray, ray.rllib  # noqa: F401 -- the expensive part of every command's start
    import rllib_moeguide.tune.cli, rllib_moeguide.rllib.sac, rllib_moeguide.rllib.ppo  # noqa: F401
    protocol_out.write("ready\n")
    protocol_out.flush()
    for line in protocol_in:
        request = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
                os.dup2(os.open(request["stdout"], os.O_WRONLY | os.O_TRUNC), 1)
                os.dup2(os.open(request["stderr"], os.O_WRONLY | os.O_TRUNC), 2)
                os.chdir(request["cwd"])
                argv = request["argv"]
                try:
                    if argv[0] == "-m":  # python -m MODULE ARGS
                        sys.argv = argv[1:]
                        runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
                    else:  # python SCRIPT ARGS: the script's directory first on the path, as python puts it
                        sys.argv = argv
                        sys.path[0] = os.path.dirname(os.path.abspath(argv[0]))
                        runpy.run_path(argv[0], run_name="__main__")
                    code = 0
                except SystemExit as exit_:
                    if exit_.code is None or isinstance(exit_.code, int):
                        code = exit_.code or 0
                    else:
                        print(exit_.code, file=sys.stderr)
                except BaseException:
                    traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        protocol_out.write(json.dumps({"returncode": os.waitstatus_to_exitcode(status)}) + "\n")
        protocol_out.flush()
""")


class _Server:
    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,  # its own process group: closing it ends a command still running too
            cwd=os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
        )
        self._read_line(300, "start")

    def _read_line(self, timeout: float, what: str) -> str:
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        line = self.proc.stdout.readline() if ready else ""
        if not line:
            self.close()
            raise RuntimeError(f"the forking command server did not {what} within {timeout:g} s (or died)")
        return line

    def run(self, argv: list[str], cwd: str, timeout: float) -> subprocess.CompletedProcess:
        with tempfile.TemporaryDirectory() as tmp:
            out, err = os.path.join(tmp, "stdout"), os.path.join(tmp, "stderr")
            for path in (out, err):
                open(path, "w").close()
            request = {"argv": argv, "cwd": cwd, "stdout": out, "stderr": err}
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            try:
                reply = json.loads(self._read_line(timeout, f"finish `python {' '.join(argv)}`"))
            except RuntimeError as err_:
                raise subprocess.TimeoutExpired([sys.executable, *argv], timeout) from err_
            with open(out) as stdout, open(err) as stderr:
                return subprocess.CompletedProcess(
                    [sys.executable, *argv], reply["returncode"], stdout.read(), stderr.read()
                )

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()


_server: _Server | None = None


def run_forked(*argv, cwd: str | None = None, timeout: float = 600, check: bool = False) -> subprocess.CompletedProcess:
    """``subprocess.run([sys.executable, *argv], capture_output=True, text=True, cwd=cwd, timeout=timeout,
    check=check)`` -- ``argv`` is ``("-m", MODULE, *args)`` or ``(SCRIPT, *args)``; ``cwd`` None: this process's
    -- forked from the pre-imported server: the same exit code, stdout and stderr."""
    global _server
    if _server is None or _server.proc.poll() is not None:
        _server = _Server()
        atexit.register(_server.close)
    proc = _server.run([str(a) for a in argv], cwd or os.getcwd(), timeout)
    if check:
        proc.check_returncode()
    return proc
