"""Spellings of numbers that the readers accept: plain ASCII decimals, as CSV writers, pandas and XML tools
write them. Python's ``int``/``float`` (and numpy's string conversion, which goes through them) also take
``1_000`` and non-ASCII digits (``١٢``, ``１２``); the readers refuse those instead of reading another value."""

from __future__ import annotations

import re

# A plain decimal number (ASCII digits, optional sign, point and exponent, surrounding blanks) or inf/nan.
NUMBER_TEXT = re.compile(r"\s*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?|inf(?:inity)?|nan)\s*", re.I | re.A)
# A plain decimal integer.
INTEGER_TEXT = re.compile(r"\s*[+-]?\d+\s*", re.A)
