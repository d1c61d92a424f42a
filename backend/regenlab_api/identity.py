"""The one spelling of an account's email, used wherever an email is stored, looked up or counted.

Two spellings that reach the same account must be one key everywhere (the account lookup, the
failed-login count, uniqueness), so this is the only place that says what "the same" means:
Unicode NFKC (so full-width or composed forms fold), surrounding whitespace and invisible
format characters removed, then case-folded.
"""

from __future__ import annotations

import unicodedata


def normalize_email(email: str) -> str:
    """The canonical form of an email address (see the module docstring)."""
    folded = unicodedata.normalize("NFKC", email)
    visible = "".join(char for char in folded if unicodedata.category(char) != "Cf")
    return visible.strip().casefold()
