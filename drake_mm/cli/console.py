"""What `drake-mm` writes to the terminal: errors always, results and short notes by default.

A stock robot file comes with many remarks: Drake's parser warns about every tag it does
not read (TIAGo: 58 lines), drake_mm says what it changed to mount the file, which links
it draws as stand-ins, Meshcat which meshes it cannot show. Each is worth keeping, none
is worth a screenful. So at the default verbosity every note is ONE line of at most
~NOTE_WIDTH characters (a note's own `summary` when it has one, else its text shortened),
Drake's log warnings likewise, and the full text of all of them goes to `notes.txt` in
the command's output directory (atomically, drake_mm/io/atomic_io.py). `-q` prints
errors only; `-v` prints everything in full, as it comes.

Notes are the warnings of NOTE_CATEGORIES; other warnings (a goal out of reach, a
network-open viewer) ask the user for something and are printed whole, on one line.
Drake's messages arrive through Python's "drake" logger (pydrake routes spdlog there).
"""

from __future__ import annotations

import contextlib
import logging
import re
import sys
import warnings
from pathlib import Path

from drake_mm.description.types import ArmFileNote
from drake_mm.io import atomic_io
from drake_mm.io.errors import printable
from drake_mm.model.arm_file import ParserWarningsNote
from drake_mm.viz.viewer import StandInVisualNote, UndrawnMeshNote

QUIET, NORMAL, VERBOSE = -1, 0, 1
NOTE_WIDTH = 100          # characters of a note's terminal line, prefix included
SUMMARY_WIDTH = 110       # a note's own one-line summary, written to fit: cut only beyond this
NOTES_FILE = "notes.txt"
NOTE_CATEGORIES = (ArmFileNote, ParserWarningsNote, StandInVisualNote, UndrawnMeshNote)

_PATH = re.compile(r"(?<![\w.:/])/(?:[^\s/:;,'\"()]+/)+([^\s/:;,'\"()]+)")   # an absolute path: its last part
_LIST = re.compile(r"\(([^()]*,[^()]*)\)")                                 # a parenthesized list


def shorten(text: str, width: int) -> str:
    """`text` as one line of at most `width` characters, keeping what it says first.

    Absolute paths become their file names, the text after the first '; ' or '. ' (reasons and
    fixes) goes, a parenthesized list of more than two items becomes its count and first item,
    other parentheticals go if still too long, and the rest is cut at a word with '…'.
    """
    text = _PATH.sub(r"\1", " ".join(str(text).split()))
    text = re.split(r"(?<=\.) |; ", text)[0]
    if len(text) <= width:
        return text

    def count(match):
        items = [item.strip() for item in match.group(1).split(",")]
        return match.group(0) if len(items) <= 2 else f"({len(items)}: {items[0]}, …)"
    text = _LIST.sub(count, text)
    if len(text) > width:
        text = re.sub(r" \((?!\d+: )[^()]*\)", "", text)
    if len(text) > width:
        text = text[:width - 1].rsplit(" ", 1)[0] + "…"
    return text


def printable_lines(text: str) -> str:
    """`printable` for each line of a text that is several lines on purpose (-v's notes in full)."""
    return "\n".join(printable(line) for line in text.split("\n"))


class _DrakeLog(logging.Handler):
    """Drake's log records, to the console (see Console.drake_record)."""

    def __init__(self, console: "Console"):
        super().__init__(logging.INFO)
        self._console = console

    def emit(self, record) -> None:
        self._console.drake_record(record)


class Console:
    """The terminal of one drake-mm command, at one verbosity (QUIET, NORMAL, VERBOSE).

    Use `capture()` around the command; `notes` keeps the full text of every note and warning.
    """

    def __init__(self, verbosity: int = NORMAL, stream=None):
        self.verbosity = verbosity
        self.notes: list[str] = []
        self.shortened = 0     # notes shown shorter than they are
        self.notes_path = None   # notes.txt, once written
        self._stream = stream
        self._said: set = set()

    @property
    def stream(self):
        return self._stream if self._stream is not None else sys.stderr

    def say(self, text: str) -> None:
        """A line of the command's own (results, where they are): not with -q."""
        if self.verbosity > QUIET:
            print(printable(text), file=self.stream, flush=True)

    def error(self, text: str) -> None:
        print(printable(text), file=self.stream, flush=True)

    def _note(self, full: str, details: list[str], short: str | None) -> None:
        # In notes.txt and with -v: the text, or (a note that lists them) its summary and a line per detail.
        entry = "\n".join([short or full, *(f"  {line}" for line in details)]) if details else full
        self.notes.append(entry)
        if self.verbosity == QUIET:
            return
        if self.verbosity == VERBOSE:
            print(printable_lines(f"drake-mm: {entry}"), file=self.stream)
            return
        prefix = "drake-mm: "
        if short is not None and len(prefix + short) <= SUMMARY_WIDTH:
            line = short
        else:
            line = shorten(short or full, NOTE_WIDTH - len(prefix))
        if line in self._said:   # the same note again (another plant of the same file)
            return
        self._said.add(line)
        if details or line != " ".join(full.split()):
            self.shortened += 1
        print(printable(prefix + line), file=self.stream)

    def showwarning(self, message, category, filename, lineno, file=None, line=None) -> None:
        """warnings.showwarning: a note shortened (NOTE_CATEGORIES), another warning whole on one line."""
        text = str(message)
        if issubclass(category, NOTE_CATEGORIES):
            self._note(text, list(getattr(message, "details", [])), getattr(message, "summary", None))
            return
        # Our warnings (a far goal, ...) name their field already; the source line adds nothing.
        self.notes.append(f"warning: {text}")
        if self.verbosity > QUIET:
            print(printable(f"drake-mm: warning: {text}".replace("\n", " ")), file=self.stream if file is None else file)

    def drake_record(self, record) -> None:
        """A record of Drake's logger: errors always, warnings as notes, INFO only with -v."""
        text = record.getMessage()
        if record.levelno >= logging.ERROR:
            self.notes.append(f"drake: {text}")
            self.error(f"drake-mm: drake: {' '.join(text.split())}")
        elif record.levelno >= logging.WARNING:
            self._note(text, [], None)
        elif self.verbosity == VERBOSE:
            print(printable_lines(f"drake-mm: drake: {text}"), file=self.stream)

    @contextlib.contextmanager
    def capture(self):
        """Routes warnings and Drake's log through this console for the block; restores both after."""
        logger = logging.getLogger("drake")
        handler = _DrakeLog(self)
        propagate = logger.propagate
        with warnings.catch_warnings():   # showwarning for this command only, restored after it
            warnings.showwarning = self.showwarning
            logger.addHandler(handler)
            logger.propagate = False   # not also through the root logger's handler
            try:
                yield self
            finally:
                logger.removeHandler(handler)
                logger.propagate = propagate

    def write_notes(self, out_dir: str | Path) -> Path | None:
        """notes.txt in `out_dir` with every note in full (atomically); an earlier run's is removed
        when this one has none. Returns its path, or None."""
        path = Path(out_dir) / NOTES_FILE
        if not self.notes:
            atomic_io.remove(path)
            return None
        self.notes_path = atomic_io.write_text(path, "\n".join(self.notes) + "\n")
        return self.notes_path


def add_verbosity_arguments(parser) -> None:
    """-q/--quiet and -v/--verbose, for every drake-mm command."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=QUIET, default=NORMAL,
                       help="errors only on stderr: no progress, notes or closing line (stdout and the files, "
                            "notes.txt included, as always)")
    group.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=VERBOSE,
                       help="print every note and Drake message in full (Drake's parser warnings line by line)")
