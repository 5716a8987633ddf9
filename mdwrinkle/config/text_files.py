"""Reading the text files a user gives (system files, metrology CSVs) as UTF-8.

A UTF-8 byte-order mark (what some Windows editors write) is accepted and
dropped; a UTF-16 or UTF-32 file, or bytes that are not UTF-8, are refused in
one line naming the file and the encoding found.
"""

from __future__ import annotations

import codecs
from pathlib import Path

from mdwrinkle.errors import ParameterError

#: Byte-order marks of the encodings that are refused, by name.
OTHER_BOMS = (
    ("UTF-32", (codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)),  # before UTF-16: BOM_UTF32_LE starts with BOM_UTF16_LE
    ("UTF-16", (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)),
)


def decode_utf8(data: bytes, path: str | Path, what: str = "text") -> str:
    """``data`` as text: UTF-8, with or without a byte-order mark.

    Raises
    ------
    ParameterError
        If ``data`` starts with a UTF-16 or UTF-32 byte-order mark, or is not
        valid UTF-8 (the message names ``path`` and the first bad byte).
    """
    for name, marks in OTHER_BOMS:
        if data.startswith(marks):
            raise ParameterError(f"{path}: encoded as {name} (byte-order mark); accepted: {what} "
                                 "in UTF-8 (save the file as UTF-8)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{path}: not UTF-8 {what} (byte {exc.start}: {exc.reason}); "
                             f"accepted: {what} in UTF-8") from None
