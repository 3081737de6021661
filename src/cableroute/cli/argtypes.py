"""Checked argument types and output-path checks shared by the commands.

Numbers are checked by argparse (``type=``), so a bad value is refused before anything runs,
with argparse's exit status 2. Output paths are checked before the work that would fill them
(an episode, a render) starts: the extension, that the path is not a folder (or a file, for an
output folder), and that the folder it goes in can be written (a probe file is created and
removed in the nearest existing folder; nothing else is created).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from cableroute.core.errors import CableRouteError


def whole(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number in ``[low, high]`` (None: unbounded)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if low is not None and value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high}, got {value}")
        return value

    parse.__name__ = "whole number"
    return parse


def real(
    low: float | None = None, high: float | None = None, *, low_open: bool = False
) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[low, high]`` (``(low, high]`` if ``low_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if low is not None and (value <= low if low_open else value < low):
            raise argparse.ArgumentTypeError(
                f"must be {'>' if low_open else '>='} {low:g}, got {value:g}"
            )
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high:g}, got {value:g}")
        return value

    parse.__name__ = "number"
    return parse


seed = whole(0, 2**32 - 1)
"""A trial or training seed: 0 .. 2**32 - 1 (a range every seeded generator accepts, legacy
``numpy.random.seed`` included)."""

positive = whole(1)
"""A count that must be at least one (workers, trials, frames, epochs, ...)."""


def _probe_folder(folder: Path, option: str, path: str) -> None:
    """Check that files can be created in ``folder`` or the folders that would be made in it."""
    q = folder
    while not q.exists():
        if q.is_symlink():
            raise CableRouteError(f"{option} {path}: {q} is a broken link")
        if q.parent == q:
            break
        q = q.parent
    if not q.is_dir():
        raise CableRouteError(f"{option} {path}: {q} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".cableroute-probe-", dir=q)
    except OSError as exc:
        raise CableRouteError(f"{option} {path}: cannot write in {q} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def not_blank(path: str | os.PathLike[str], option: str) -> None:
    """Refuse an empty or blank path (``--out ""`` would write into the current folder)."""
    if not str(path).strip():
        raise CableRouteError(f"{option}: expected a path, got {str(path)!r}")


def given(args: argparse.Namespace, name: str, default: object = None) -> bool:
    """Whether option ``name`` (its ``dest``) holds other than ``default``, its value when not
    given: an option set to its default changes nothing, whatever the other options say."""
    return getattr(args, name, default) != default


def output_file(path: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None:
    """Check an output file before any work: its extension, not a folder, writable.

    Args:
        path: the path given (None: option not given, nothing checked).
        option: the option's name for the message (``--json``).
        suffixes: accepted extensions, lower case with the dot (``(".mp4", ".gif")``).

    Returns:
        The path, or None.

    Raises:
        CableRouteError: one line saying what is wrong.
    """
    if path is None:
        return None
    not_blank(path, option)
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise CableRouteError(
            f"{option} {path}: expected a {' or '.join(suffixes)} file name, got "
            + (f"{p.suffix!r}" if p.suffix else "no extension")
        )
    if p.is_dir():
        raise CableRouteError(f"{option} {path}: is a folder, expected a file")
    if p.exists() and not os.access(p, os.W_OK):
        raise CableRouteError(f"{option} {path}: the file exists and cannot be written")
    _probe_folder(p.parent, option, path)
    return p


def output_folder(path: str | os.PathLike[str], option: str) -> Path:
    """Check an output folder before any work: not a file, and it can be made and written.

    Raises:
        CableRouteError: one line saying what is wrong.
    """
    not_blank(path, option)
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CableRouteError(f"{option} {path}: is a file; {option} names a folder")
    _probe_folder(p, option, str(path))
    return p


__all__ = [
    "given",
    "not_blank",
    "output_file",
    "output_folder",
    "positive",
    "real",
    "seed",
    "whole",
]
