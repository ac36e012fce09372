"""Text labels: left/right word swapping for mirrored samples."""

from __future__ import annotations

import re

_PAIRS = {"left": "right", "right": "left", "clockwise": "counterclockwise", "counterclockwise": "clockwise"}
_WORD = re.compile(r"\b(left|right|counterclockwise|clockwise)\b", re.IGNORECASE)


def swap_left_right_words(text: str, official: bool = False) -> str:
    """The text of a left/right-mirrored motion.

    Default: whole words ``left <-> right`` and ``clockwise <-> counterclockwise``,
    keeping capitalisation. ``official=True`` reproduces the official chain of
    ``str.replace`` calls, whose quirks are that substrings swap too ("leftover" ->
    "rightover") and that "counterclockwise" becomes "countercounterclockwise".
    """
    if official:
        return (
            text.replace("left", "tmp").replace("right", "left").replace("tmp", "right")
            .replace("clockwise", "tmp").replace("counterclockwise", "clockwise").replace("tmp", "counterclockwise")
        )

    def swap(match: re.Match[str]) -> str:
        word = match.group(0)
        out = _PAIRS[word.lower()]
        return out.capitalize() if word[0].isupper() else out

    return _WORD.sub(swap, text)
