"""Name look-ups that fail with the closest valid names, for error messages users can act on."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


def closest(name: str, valid: Iterable[str], n: int = 3) -> list[str]:
    """Up to ``n`` names of ``valid`` that look most like ``name``."""
    valid = list(valid)
    found = difflib.get_close_matches(name, valid, n=n, cutoff=0.5)
    return found or sorted(valid)[:n]


def unknown(kind: str, name: str, owner: str, valid: Iterable[str]) -> str:
    """Message for an unknown ``kind`` (``variable``, ``parameter``, ``slave``) of ``owner``."""
    hint = ", ".join(repr(c) for c in closest(name, valid))
    return f"{owner} has no {kind} {name!r}; closest valid names: {hint}"
