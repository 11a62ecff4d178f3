"""The one documented error type for bad input.

Every expected problem with a user's file (missing, unreadable, malformed, out-of-range values)
raises :class:`DescentInputError` naming the file and, where they apply, the row and field.
Tools catch it at the command-line boundary and print the message without a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union


class DescentInputError(ValueError):
    """Bad or missing input, with its location.

    Args:
        message: What is wrong, in words.
        file: The file concerned (or ``None`` when no file is involved, e.g. an unknown airport code).
        row: 1-based data row (header excluded) or record number, where it applies.
        field: Column, key or XML attribute name, where it applies.
    """

    def __init__(
        self,
        message: str,
        file: Optional[Union[str, Path]] = None,
        row: Optional[int] = None,
        field: Optional[str] = None,
    ) -> None:
        self.message = message
        self.file = str(file) if file is not None else None
        self.row = row
        self.field = field
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.file is not None:
            where.append(f"file {self.file}")
        if self.row is not None:
            where.append(f"row {self.row}")
        if self.field is not None:
            where.append(f"field '{self.field}'")
        prefix = ", ".join(where)
        return f"{prefix}: {self.message}" if prefix else self.message
