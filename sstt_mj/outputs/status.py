"""What a run's status means, and the exit codes of ``sstt``.

Every run (``sstt run``, a sweep point, the library's :func:`sstt_mj.assemble.run`) ends with
exactly one of these statuses in ``summary.json``'s ``"status"``:

``ok``
    Completed, and inside every limit of the rig as configured.
``limits exceeded``
    Completed, but the test as configured does not fit the rig: the stroke passed its
    limit, the force sat at capacity for more than the stated share of the run, the valve
    saturated. The report names which. Exit 0 (so the paper case still completes);
    ``--strict`` makes it :data:`EXIT_STRICT`.
``unstable``
    Diverged or left the physical range (the piston left the cylinder); stopped early,
    what was recorded is kept. Exit :data:`EXIT_UNSTABLE`.
``error``
    A fault of the input or of the software. Exit :data:`EXIT_ERROR`.
"""

from __future__ import annotations

OK = "ok"
LIMITS_EXCEEDED = "limits exceeded"
UNSTABLE = "unstable"
ERROR = "error"
STATUSES = (OK, LIMITS_EXCEEDED, UNSTABLE, ERROR)

EXIT_OK = 0
EXIT_STRICT = 1  # limits exceeded under --strict
EXIT_ERROR = 2
EXIT_UNSTABLE = 3


def exit_code(status: str, strict: bool = False) -> int:
    """The process exit code of a run that ended with ``status``."""
    if status == OK:
        return EXIT_OK
    if status == LIMITS_EXCEEDED:
        return EXIT_STRICT if strict else EXIT_OK
    if status == UNSTABLE:
        return EXIT_UNSTABLE
    if status == ERROR:
        return EXIT_ERROR
    raise ValueError(f"unknown run status {status!r}; known: {', '.join(STATUSES)}")
