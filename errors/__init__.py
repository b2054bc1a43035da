"""The project's own errors: one base class that every package may import (this package
imports nothing). A `SmilError` is something the user can act on (bad input, a file that
is not what it should be, a state that refuses the request): `smil` prints it as one line
and exits with code 2, the server answers it as `{"detail"}` with a 4xx code. Anything
else is a bug and keeps its traceback."""


class SmilError(Exception):
    """Base of every error of ours that is meant for the user."""


class UsageError(SmilError, ValueError):
    """A command-line value that cannot be used (exit code 2, naming the value)."""
