"""Writing ``recording.rrd`` in a separate process, while the run's other files are written.

:func:`start` launches a new Python (``sys.executable``) running :func:`main` ``PATH
PARENT_PID`` (the same ``sstt_mj`` as this process's) and returns a
:class:`RecordingProcess`; :meth:`RecordingProcess.send` hands it the
:func:`~sstt_mj.outputs.replay.recording_payload` (pickled through the child's stdin, its
length first, from a thread, so the parent goes on at once); :meth:`RecordingProcess.wait`
waits for the file and raises :class:`RecordingFailed` with the child's own message when it
could not be written.

The child imports rerun while the payload comes in, writes the recording to a temporary
name beside ``PATH`` and moves it into place (:func:`sstt_mj.outputs.files.atomic_path`):
the same :func:`~sstt_mj.outputs.replay.write_payload` as the in-process
:func:`~sstt_mj.outputs.replay.write_recording`, so the two files hold the same values to
the bit. It imports nothing of the run (no configuration, MuJoCo or SciPy: the payload is
plain data), and blocks pandas, which pyarrow would otherwise import (0.3 s) on its first
conversion of a Python list only to ask whether the list is a pandas object.

The child lives no longer than its parent needs it: the parent keeps the child's stdin open
until :meth:`~RecordingProcess.wait` returns; end of file there (the parent was killed, or
gave up: :meth:`~RecordingProcess.cancel`) or a new parent process id makes the child remove
its temporary file and exit at once.

A new process rather than :mod:`multiprocessing`: the child never re-imports the parent's
``__main__`` (a user's script without a main guard, ``sstt``'s entry point, pytest), starts
from a daemonic worker too, and its stdin is the one channel for the data and for the
parent's liveness.
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

EXIT_PARENT_GONE = 3
"""The child's exit code when its parent went away before the recording was written."""


class RecordingFailed(Exception):
    """The child could not write the recording; the message is its own error line."""


def can_start() -> bool:
    """Whether a child may be started here: an interpreter to start, and not a daemonic
    :mod:`multiprocessing` worker (a sweep's workers keep the cores busy already)."""
    import multiprocessing

    return bool(sys.executable) and not multiprocessing.current_process().daemon


class RecordingProcess:
    """A child writing one recording to ``path``; see the module's docstring."""

    def __init__(self, path):
        self.path = Path(path)
        self._log = tempfile.TemporaryFile()   # the child's stdout and stderr: never blocks
        root = str(Path(__file__).resolve().parents[2])   # the sstt_mj this process runs
        boot = (f"import sys; p = {root!r}; p in sys.path or sys.path.insert(0, p); "
                f"from {__name__} import main; main(sys.argv[1:])")
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", boot, str(self.path), str(os.getpid())],
                stdin=subprocess.PIPE, stdout=self._log, stderr=subprocess.STDOUT)
        except BaseException:
            self._log.close()
            raise
        self._sender: threading.Thread | None = None
        self._send_error: BaseException | None = None

    def send(self, payload: dict) -> None:
        """Hand the child its payload (from a thread: returns at once)."""
        def run():
            try:
                data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
                self._proc.stdin.write(struct.pack(">Q", len(data)))
                self._proc.stdin.write(data)
                self._proc.stdin.flush()
            except (OSError, ValueError) as exc:   # the child ended first: wait() says why
                self._send_error = exc

        self._sender = threading.Thread(target=run, name="sstt-recording-send", daemon=True)
        self._sender.start()

    def wait(self) -> Path:
        """Wait for the child; the path of the recording, or :class:`RecordingFailed`."""
        try:
            if self._sender is not None:
                self._sender.join()
            code = self._proc.wait()
            self._log.seek(0)
            said = self._log.read().decode("utf-8", "replace").strip().splitlines()
        finally:
            self._close()
            self._log.close()
        if code == 0 and self._send_error is None:
            return self.path
        errors = [line[len("error: "):] for line in said if line.startswith("error: ")]
        why = (errors[-1] if errors else said[-1] if said
               else f"killed by signal {-code}" if code < 0 else f"exit code {code}")
        raise RecordingFailed(f"the process writing it failed: {why}")

    def cancel(self) -> None:
        """Stop the child (the parent failed): it removes its temporary file and exits."""
        try:
            self._close()
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        finally:
            self._log.close()

    def _close(self) -> None:
        try:
            if self._proc.stdin and not self._proc.stdin.closed:
                self._proc.stdin.close()
        except OSError:
            pass


def start(path) -> RecordingProcess:
    """Start the child that will write ``path`` (OSError when no process can be started)."""
    return RecordingProcess(path)


class _NoPandas:
    """An import finder for which pandas is not installed: ``import pandas`` raises
    ModuleNotFoundError, as where it is absent, so pyarrow goes on without it. (Not
    ``sys.modules["pandas"] = None``: Cython's import, pyarrow's, takes that None for the
    module and fails on it.)"""

    def find_spec(self, name, path=None, target=None):   # None: another finder's turn
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError(f"No module named {name!r} (not needed to write a "
                                      "recording)", name=name)


def _watch_parent(parent: int, stdin) -> None:
    """Return once the parent is gone: end of file on stdin, or a new parent process."""
    fd = stdin.fileno()
    if os.name != "posix":
        while stdin.read(1):
            pass
        return
    while os.getppid() == parent:
        ready, _, _ = select.select([fd], [], [], 1.0)
        if ready and not os.read(fd, 1):
            return


def main(argv: list[str]) -> None:
    """The child: ``PATH PARENT_PID``; exits 0 once ``PATH`` is written, else 1 with an
    ``error: ...`` line (or :data:`EXIT_PARENT_GONE`)."""
    path, parent = Path(argv[0]), int(argv[1])
    try:   # below the parent: rerun's own threads take the cores the parent leaves idle,
        os.nice(10)   # never its figures' (on 2 cores: the recording's cost, not its CPU)
    except (AttributeError, OSError):
        pass
    temporary: list[Path] = []
    box: dict = {}
    arrived = threading.Event()

    def receive():   # bytes only: no import in this thread (the main one imports rerun)
        stdin = os.fdopen(0, "rb", closefd=False)   # not sys.stdin: no lock at shutdown
        head, data, size = stdin.read(8), b"", -1
        if len(head) == 8:
            size = struct.unpack(">Q", head)[0]
            data = stdin.read(size)
        whole = len(data) == size   # else the parent went away before or while sending
        if whole:
            box["data"] = data
        arrived.set()
        if whole:   # (not box: the main thread takes the data out of it)
            _watch_parent(parent, stdin)
        for tmp in temporary:
            tmp.unlink(missing_ok=True)
        os._exit(EXIT_PARENT_GONE)

    threading.Thread(target=receive, name="sstt-recording-receive", daemon=True).start()
    if "pandas" not in sys.modules:   # see the module's docstring
        sys.meta_path.insert(0, _NoPandas())
    try:
        import rerun.blueprint  # noqa: F401  (imported while the payload comes in)

        from sstt_mj.outputs import files
        from sstt_mj.outputs.replay import write_payload

        arrived.wait()
        if "data" not in box:   # the parent went away first
            os._exit(EXIT_PARENT_GONE)
        payload = pickle.loads(box.pop("data"))
        with files.atomic_path(path) as tmp:
            temporary.append(tmp)
            write_payload(payload, tmp)
    except BaseException as exc:
        print(f"error: {type(exc).__name__}: {exc}", flush=True)
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1:])
