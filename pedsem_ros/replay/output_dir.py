"""The replay's output directory: which existing paths it may replace, and the atomic swap.

Nothing of the user's is ever deleted. An ``--out`` that exists must be an empty directory or a
previous pedsem output, recognised by the :data:`OUTPUT_MARKER` file every output carries
(:func:`check_replaceable`, before anything plays). The finished output replaces it in one
rename (:func:`move_into_place`), through a fresh hidden name, never a name a user could own.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from .inputs import ReplayInputError

__all__ = ['OUTPUT_MARKER', 'MARKER_TEXT', 'check_replaceable', 'move_into_place']

#: The file that marks a directory as a pedsem replay output, which a later replay may replace.
OUTPUT_MARKER = '.pedsem-output'
MARKER_TEXT = 'written by pedsem replay: a later replay with the same --out may replace this directory\n'


def check_replaceable(path: Path) -> None:
    """Refuse a path that a replay would replace but that is not a pedsem output: an existing
    file, or a directory that is neither empty nor marked with :data:`OUTPUT_MARKER`."""
    if not path.exists() and not path.is_symlink():
        return
    if not path.is_dir() or path.is_symlink():
        raise ReplayInputError(f'{path} exists and is not a directory: give --out a new directory')
    if (path / OUTPUT_MARKER).is_file() or not any(path.iterdir()):
        return
    raise ReplayInputError(f'{path} exists and is not a pedsem output (no {OUTPUT_MARKER} in it): give --out a '
                           'new or empty directory, or a previous output to replace; nothing was changed')


def move_into_place(work: Path, out: Path) -> None:
    """Replace ``out`` (checked by :func:`check_replaceable`) by the finished ``work`` directory,
    never leaving a half-written ``out``; the old output goes aside under a fresh hidden name in
    the same directory, then is removed."""
    if not out.exists():
        os.replace(work, out)
        return
    aside = Path(tempfile.mkdtemp(prefix=f'.{out.name}.replaced-', dir=out.parent))
    os.replace(out, aside / out.name)
    os.replace(work, out)
    shutil.rmtree(aside)
