"""Text that users give RegenLab and other users see (file names, device and clinic names).

Control characters, bidirectional overrides and isolates (U+202A–U+202E, U+2066–U+2069),
other invisible format characters and line/paragraph separators are removed, so a name
cannot pose as another in the UI ("invoice\u202egpj.exe" showing as "invoiceexe.jpg") or
break a line in a table or a log; the rest is NFC-normalised and stripped.
"""

from __future__ import annotations

import unicodedata

_REMOVED_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})


def clean_display_text(raw: str) -> str:
    """`raw` without invisible or direction-changing characters (see the module docstring)."""
    composed = unicodedata.normalize("NFC", raw)
    return "".join(char for char in composed if unicodedata.category(char) not in _REMOVED_CATEGORIES).strip()
