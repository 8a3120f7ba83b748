"""The exit codes of every dobc_ros command and node process: one table.

``dobc-sim``, ``dobc-launch``, ``dobc-compare``, ``dobc-montecarlo``, ``dobc-bound``,
``msg-tools`` and the node executables return these. The numbers follow the usual
shell conventions: 0 success, 1 a diagnosed failure (bad input), 2 a usage error
(argparse's own code), 70 an internal error (BSD sysexits ``EX_SOFTWARE``) and
130 = 128 + SIGINT for an interrupted run.
"""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """Process exit codes shared by every command-line tool and node of the package."""

    #: finished as asked (a node: ``stop_time`` reached or shut down)
    OK = 0
    #: a diagnosed failure: bad input, a parameter refused, a file that cannot be read
    ERROR = 1
    #: bad command-line usage (argparse exits with 2 too)
    USAGE = 2
    #: the closed loop diverged (non-finite or out-of-bound state, singular gain)
    DIVERGED = 3
    #: ``dobc-launch``: a node process died
    NODE_DIED = 4
    #: an unexpected exception, i.e. a bug (sysexits EX_SOFTWARE)
    SOFTWARE = 70
    #: interrupted by SIGINT (128 + 2)
    INTERRUPTED = 130
