"""The one error type of bad input: it names the file, the field and the problem, on one line."""

from __future__ import annotations

import contextlib
from pathlib import Path


def one_line(text) -> str:
    """The text with every line break (\\n, \\r, \\u2028, ...) turned into a space."""
    return " ".join(str(text).splitlines())


def printable(text) -> str:
    """The text with every control or format character escaped (a newline as \\n, ESC as \\x1b), for a
    terminal: a path may hold any byte but '/', and printed raw an escape sequence rewrites the screen."""
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in str(text))


class InputError(ValueError):
    """A malformed robot description or scenario: names the file and the field.

    The message is always one line: "<source>: <field>: <problem>".
    """

    def __init__(self, source: str | Path | None, field: str, problem: str):
        self.source = one_line(source) if source is not None else "<data>"
        self.field = one_line(field)
        self.problem = one_line(problem)
        where = f"{self.source}: {self.field}" if self.field else self.source
        super().__init__(f"{where}: {self.problem}")


@contextlib.contextmanager
def raising_as(error_type):
    """Re-raises any InputError inside the block as `error_type` (same message)."""
    try:
        yield
    except InputError as e:
        if isinstance(e, error_type):
            raise
        raise error_type(e.source, e.field, e.problem) from None


def one_line_error(e: BaseException, limit: int = 300) -> str:
    """An exception from a library (Drake's parser, its YAML loader) as one short line for a message."""
    return " ".join(str(e).split())[:limit]
