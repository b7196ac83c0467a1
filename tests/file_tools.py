"""Helpers of the tests that read files: a shipped file with one piece of text changed
(the bad-file tests), the parameter table of a doc (the docs' tests)."""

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


#: The header of a node's parameter table in the docs (april_description.parameters.markdown).
PARAMETER_TABLE_HEADER = "| parameter | default | range | what it is |"


def parameter_table(doc: Path) -> str:
    """The one parameter table of the Markdown file ``doc``: its lines from the header
    (PARAMETER_TABLE_HEADER) to the last row, joined by newlines."""
    lines = Path(doc).read_text().splitlines()
    starts = [i for i, line in enumerate(lines) if line == PARAMETER_TABLE_HEADER]
    assert len(starts) == 1, f"{doc} has {len(starts)} parameter tables, not one"
    end = starts[0]
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "\n".join(lines[starts[0]:end])
