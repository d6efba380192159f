"""Sections of REPRODUCTION.md that different studies write, each regenerated on its own.

Holds :func:`with_section` and :func:`keep_sections`; :func:`read_file` and :func:`write_file`
check such a file before any work and replace it atomically. A section is the text between
``<!-- section: NAME -->`` and ``<!-- end of section: NAME -->``, each marker alone on its line;
the paper's sweep writes the rest of the file. Regenerating the file keeps the sections;
regenerating a section keeps the rest, so ``make reproduction`` can run the studies one after
another into one file.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shlex
import stat
import tempfile
from pathlib import Path
from typing import NoReturn

_START = "<!-- section: {} -->"
_END = "<!-- end of section: {} -->"
#: A marker is a line of its own. The check (:func:`check_markers`) and the rewrites
#: (:func:`_spans`) read the markers with this one pattern; a marker-like text inside a line
#: (``<!-- section: X --> (note)``) is refused by the check, not skipped by the rewrite.
_MARKER = re.compile(r"^<!-- (?P<end>end of )?section: (?P<name>[^>]*?) -->$", re.M)
_ANY_MARKER = re.compile(r"<!-- (?:end of )?section: [^>]*? -->")


#: The longest section name (it is a heading and two markers).
MAX_NAME = 200


def check_name(name: str) -> str:
    """``name`` if it can name a section (one printable line without ``<`` or ``>``).

    Raises:
        ValueError: Naming ``--section`` and what is allowed.
    """
    if (
        not isinstance(name, str)
        or not name.strip()
        or not name.isprintable()  # no line or page breaks of any kind, no control characters
        or set("<>") & set(name)
        or len(name) > MAX_NAME
    ):
        shown = name if not isinstance(name, str) or len(name) <= 60 else name[:60] + "…"
        raise ValueError(
            f"--section {shown!r}: give a printable one-line name of at most {MAX_NAME} "
            "characters, without '<' or '>'"
        )
    return name.strip()


def check_markers(text: str, where: str) -> None:
    """Refuse ``text`` whose section markers do not pair up, each name once.

    A marker without its end (a file edited by hand) would make a rewrite swallow the text
    after it; a name twice, leave a stale copy.

    Raises:
        ValueError: Naming ``where`` and the section.
    """
    alone = {match.start() for match in _MARKER.finditer(text)}
    for match in _ANY_MARKER.finditer(text):
        if match.start() not in alone:
            line = text.count("\n", 0, match.start()) + 1
            raise ValueError(
                f"{where}: line {line}: the marker {match.group(0)!r} must be alone on its line"
            )
    open_name: str | None = None
    seen: set[str] = set()
    for match in _MARKER.finditer(text):
        name = match.group("name")
        if match.group("end") is None:
            if open_name is not None:
                raise ValueError(f"{where}: section {open_name!r} has no end marker")
            if name in seen:
                raise ValueError(f"{where}: section {name!r} appears twice; keep one")
            open_name = name
            seen.add(name)
        elif name != open_name:
            raise ValueError(f"{where}: an end marker of section {name!r} without its start")
        else:
            open_name = None
    if open_name is not None:
        raise ValueError(f"{where}: section {open_name!r} has no end marker")


def _spans(text: str) -> list[tuple[str, int, int]]:
    """(name, start, end) of each section of ``text``, read from the markers as checked.

    ``end`` includes the end marker's line break.
    """
    spans, opened = [], None
    for match in _MARKER.finditer(text):
        name = match.group("name")
        if match.group("end") is None:
            opened = (name, match.start())
        elif opened is not None and opened[0] == name:
            end = match.end() + (text[match.end() : match.end() + 1] == "\n")
            spans.append((name, opened[1], end))
            opened = None
    return spans


def sections(text: str) -> list[str]:
    """The sections in ``text``, markers included, in order."""
    return [text[start:end].rstrip("\n") + "\n" for _, start, end in _spans(text)]


def keep_sections(old: str, new: str) -> str:
    """``new`` followed by the sections of ``old`` that ``new`` does not hold."""
    held = {name for name, _, _ in _spans(new)}
    kept = [
        old[start:end].rstrip("\n") + "\n" for name, start, end in _spans(old) if name not in held
    ]
    return new if not kept else new.rstrip("\n") + "\n\n" + "\n".join(kept)


def with_section(old: str, name: str, body: str) -> str:
    """``old`` with the section ``name`` replaced by ``body`` (appended if it had none)."""
    block = f"{_START.format(name)}\n{body.rstrip()}\n{_END.format(name)}\n"
    for held, start, end in _spans(old):
        if held == name:
            return old[:start] + block + old[end:]
    return (old.rstrip("\n") + "\n\n" if old.strip() else "") + block


def check_path(path: Path, flag: str) -> None:
    """Refuse a path that the file's regeneration commands could not quote.

    The commands of a section name its folders; a name holding a section marker's ``<!--``
    or ``-->``, or a line break or another unprintable character, would break the file's
    markers (the tool would then refuse its own file) or the command's line.

    Raises:
        ValueError: One line naming ``flag`` and what is allowed.
    """
    text = Path(path).as_posix()
    if "<!--" in text or "-->" in text or not text.isprintable():
        raise ValueError(
            f"{flag} {text!r}: a folder or file named in REPRODUCTION.md must be printable and "
            "hold neither '<!--' nor '-->'; rename it"
        )


def linker(folder: Path, markdown: Path | None):
    """A function giving a Markdown link to a file of ``folder``, from ``markdown``'s folder.

    Without ``markdown`` (no file to link from), the name in code quotes.
    """
    if markdown is None:
        return lambda name: f"`{name}`"
    where = Path(os.path.relpath(Path(folder).resolve(), Path(markdown).resolve().parent))
    return lambda name: f"[`{name}`]({(where / name).as_posix()})"


def quoted(path: Path) -> str:
    """``path`` as a shell word of the regeneration commands."""
    return shlex.quote(Path(path).as_posix())


def demote(text: str, title: str) -> str:
    """A whole report as a section: its title replaced by ``## title``, headings one deeper."""
    lines, fenced = [], False
    for number, line in enumerate(text.splitlines()):
        if line.startswith("```"):
            fenced = not fenced
        if number == 0 and line.startswith("# "):
            line = f"## {title}"
        elif not fenced and re.match(r"#+ ", line):
            line = "#" + line
        lines.append(line)
    return "\n".join(lines) + "\n"


def read_file(path: Path, flag: str) -> str:
    """The text of the markdown file ``path`` ("" if it does not exist yet), fit to be rewritten.

    Checked before any work starts, so that a study does not run for minutes and then fail
    to write: ``path`` must be a regular file (not a link, whose target would be replaced,
    nor a device or a pipe), writable (its mode grants the owner write access, so that a file
    made read-only on purpose stays so even for root), in a writable folder (the new text is
    written beside it and renamed over), UTF-8 text with sound section markers.

    Raises:
        ValueError: One line naming ``flag``, ``path`` and what is allowed.
    """
    path = Path(path)
    named = f"{flag} {path}"
    if not path.parent.is_dir():
        raise ValueError(f"{named}: no folder {path.parent}")
    if path.is_symlink():
        raise ValueError(f"{named} is a symbolic link, not a regular file; name the file itself")
    if path.is_dir():
        raise ValueError(f"{named} is a folder; name a file")
    if path.exists() and not path.is_file():
        raise ValueError(f"{named} is not a regular file; name a file")
    if path.exists() and (not os.access(path, os.W_OK) or not path.stat().st_mode & stat.S_IWUSR):
        raise ValueError(f"{named} is read-only; make it writable (chmod u+w) or name another")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ValueError(f"{named}: the folder {path.parent} is not writable")
    if not path.exists():
        return ""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{named}: not a UTF-8 text file; name another") from None
    except OSError as error:
        raise ValueError(f"{named}: cannot read it ({_reason(error)})") from None
    check_markers(text, named)
    return text


def stage_file(path: Path, text: str, flag: str) -> Path:
    """Write ``text`` to a new file beside ``path``, to be renamed over it (``os.replace``).

    The new file takes the mode of the file it replaces (a new file: 0666 less the umask), and
    is flushed to disk, so that the rename leaves either the old text or the new, whole.

    Raises:
        ValueError: One line naming ``flag`` and ``path`` if it cannot be written (a full
            disk); nothing is left behind.
    """
    path = Path(path)
    try:
        mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else _new_file_mode()
        handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise ValueError(f"{flag} {path}: cannot write it ({_reason(error)})") from None
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(name, mode)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(name)
        if isinstance(error, OSError):
            raise ValueError(f"{flag} {path}: cannot write it ({_reason(error)})") from None
        raise
    return Path(name)


def write_file(path: Path, text: str, flag: str) -> None:
    """Replace ``path`` by ``text`` atomically (:func:`stage_file`, then ``os.replace``).

    Raises:
        ValueError: One line naming ``flag`` and ``path``; the old file is left as it was.
    """
    staged = stage_file(path, text, flag)
    try:
        os.replace(staged, path)
    except OSError as error:
        with contextlib.suppress(OSError):
            staged.unlink()
        raise ValueError(f"{flag} {path}: cannot write it ({_reason(error)})") from None


def _reason(error: OSError) -> str:
    return error.strerror or " ".join(str(error).split()) or type(error).__name__


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        # One line, as the mesa-rtd command's errors (argparse adds the usage above it).
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def ascii_int(text: str) -> int:
    """``text`` as a whole number written with the digits 0-9 (an argparse ``type``).

    Raises:
        argparse.ArgumentTypeError: For anything else; ``int()`` alone reads any script's
            digits ("٣" is 3).
    """
    if text.strip().isascii():
        try:
            return int(text)
        except ValueError:
            pass
    raise argparse.ArgumentTypeError(f"expected a whole number in digits 0-9, got {text!r}")


def study_parser(
    prog: str, description: str, *, out: Path, out_help: str, section: str
) -> argparse.ArgumentParser:
    """The command-line parser of a study that writes a section, with its shared flags.

    ``--out`` (the study's folder), ``--markdown`` (the file whose section is written),
    ``--section`` and ``--processes``; a refusal is one line with exit code 2. A study adds
    its own flags to it.
    """
    parser = _OneLineParser(prog=prog, description=description)
    parser.add_argument("--out", type=Path, default=out, help=f"{out_help} (default: %(default)s)")
    parser.add_argument(
        "--markdown",
        type=Path,
        default=Path("REPRODUCTION.md"),
        help="the file whose section is written (default: %(default)s)",
    )
    parser.add_argument(
        "--section",
        metavar="NAME",
        default=section,
        help="the section of --markdown to write (default: %(default)s)",
    )
    parser.add_argument(
        "--processes", type=ascii_int, default=2, help="worker processes, 1-256 (default: 2)"
    )
    return parser


def _new_file_mode() -> int:
    # The umask can only be read by setting it; 0o077 meanwhile errs on the private side.
    mask = os.umask(0o077)
    os.umask(mask)
    return 0o666 & ~mask


__all__ = [
    "ascii_int",
    "check_markers",
    "check_name",
    "check_path",
    "demote",
    "keep_sections",
    "quoted",
    "read_file",
    "sections",
    "stage_file",
    "study_parser",
    "with_section",
    "write_file",
]
