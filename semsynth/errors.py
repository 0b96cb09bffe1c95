"""The one exception type that the command line turns into a clean exit.

Every check on user input raises :class:`InputError` (a ``ValueError`` so that the
Python API reads naturally) with a message that names the file and what is wrong.
``semsynth.cli`` prints that message as one line on stderr and exits with code 2.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad user input: a file, an argument or a value that cannot be used.

    ``source`` is the file (or argument) at fault; it is prefixed to the message so
    that the single stderr line tells the user where to look.
    """

    def __init__(self, message: str, source: str | Path | None = None, line: int | None = None):
        self.source = None if source is None else str(source)
        self.line = line
        self.reason = message
        where = ""
        if self.source is not None:
            where = self.source + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + message)
