"""Write a command's outputs so that nothing is lost and nothing partial is left.

Outputs are written into a hidden temporary folder beside the destination and moved
into place only when every file is complete. A destination that holds files is
refused unless ``force`` is given; even then only the files the command writes are
replaced and every other file is kept. A failure or an interrupt (Ctrl-C) removes the
temporary folder.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from crowdmocap import interrupts
from crowdmocap.errors import OutputExistsError

__all__ = ["check_output_dir", "partial_folder", "staged_output"]


def check_output_dir(out: Path, *, force: bool) -> None:
    """Refuse an output folder that would lose data.

    Raises
    ------
    OutputExistsError
        When ``out`` is a file, or a folder that is not empty and ``force`` is False.
    """
    if out.exists() and not out.is_dir():
        raise OutputExistsError(
            "The output path exists and is not a folder",
            path=str(out),
            hint="give --out a folder that does not exist or is empty",
        )
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputExistsError(
            "The output folder is not empty",
            path=str(out),
            hint="choose an empty or new folder, or pass --force to replace the files "
            "crowdmocap writes (other files are kept)",
        )


@contextlib.contextmanager
def staged_output(out: str | Path, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``out``; move its files into ``out`` on success.

    Parameters
    ----------
    out
        Destination folder: absent or empty, or any folder when ``force``.
    force
        Replace the files this command writes in a non-empty ``out``; keep the others.

    Yields
    ------
    Path
        The temporary folder to write into.
    """
    out = Path(out)
    check_output_dir(out, force=force)
    parent = out.parent if str(out.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    with partial_folder(parent, out.name) as staging:
        yield staging
        _move_into_place(staging, out, force=force)


@contextlib.contextmanager
def partial_folder(parent: Path, name: str) -> Iterator[Path]:
    """Make a hidden ``.NAME.<random>.partial`` folder in ``parent``; remove it on exit.

    The name is chosen before the folder exists and the folder is made inside the same
    ``try`` that removes it, so an interrupt at any point after it is made (a Ctrl-C
    arrives between any two steps) still removes it. It is not private: it follows the
    umask, as the outputs moved out of it should.
    """
    staging = _free_name(parent, name)
    ours = True
    try:
        try:
            os.mkdir(staging)
        except FileExistsError:
            ours = False  # someone else's: leave it alone
            raise
        yield staging
    finally:
        if ours:
            shutil.rmtree(staging, ignore_errors=True)


def _free_name(parent: Path, name: str) -> Path:
    """A hidden, random, unused folder name for ``name`` in ``parent``."""
    while True:
        candidate = parent / f".{name}.{secrets.token_hex(8)}.partial"
        if not os.path.lexists(candidate):
            return candidate


def _move_into_place(staging: Path, out: Path, *, force: bool) -> None:
    interrupts.check()  # an interrupt Python swallowed still stops the move
    check_output_dir(out, force=force)  # the folder may have changed meanwhile
    if not out.exists():
        with contextlib.suppress(FileNotFoundError):
            os.rmdir(out)
        staging.rename(out)
        return
    for item in sorted(staging.iterdir()):
        target = out / item.name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(item, target)
