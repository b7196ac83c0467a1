"""Helpers of the bad-file tests: a shipped file with one piece of text changed."""

from pathlib import Path


def edited_copy(source: Path, folder: Path, old: str, new: str, count: int = -1) -> Path:
    """Write ``source`` into ``folder`` with ``old`` replaced by ``new``; return the copy.

    ``old`` must be in the file, so that a test never passes on an edit that did nothing.
    """
    text = Path(source).read_text()
    assert old in text, f"{old!r} is not in {source}"
    path = Path(folder) / Path(source).name
    path.write_text(text.replace(old, new, count))
    return path
