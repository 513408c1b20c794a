"""User-facing errors.

Every mistake a user can make (a bad image, a malformed label, an unknown config key, a
mismatched checkpoint) is raised as :class:`LinknetError`, whose message is one line that names
the file and the fault. The command-line entry points print that line and exit non-zero; any other
exception is a bug in linknet and keeps its traceback.
"""

from __future__ import annotations

import os


class LinknetError(Exception):
    """A one-line, user-facing error: ``path: what is wrong``."""

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        text = " ".join(str(message).split())
        super().__init__(f"{self.path}: {text}" if self.path else text)
