"""Exit codes of ``pmp-shoot`` (documented in the README and in `pmp_shoot.cli`)."""

from __future__ import annotations

#: done (converged, verified)
EXIT_OK = 0
#: computed, but not converged or a condition fails (the reason on one line)
EXIT_NOT_CONVERGED = 1
#: bad input: a one-line message, checked before any computation
EXIT_BAD_INPUT = 2
#: pmp_shoot could not do what was asked (a limit, a failed write)
EXIT_FAILED = 3
#: an internal error (a bug): one line, the traceback with --debug
EXIT_INTERNAL = 4
#: interrupted (Ctrl-C)
EXIT_INTERRUPTED = 130
#: terminated (SIGTERM): 128 + 15, as a shell reports it
EXIT_TERMINATED = 143
