"""Case texts for tests that write a variant of a shipped case file."""

from __future__ import annotations


def with_wear(text: str, lines: str) -> str:
    """The case text with ``lines`` (TOML key lines) added to its [wear] table, which is
    made when the case has none (a second [wear] header would not be valid TOML)."""
    lines = lines.strip("\n") + "\n"
    if "\n[wear]\n" in text:
        return text.replace("\n[wear]\n", "\n[wear]\n" + lines, 1)
    return text.rstrip("\n") + "\n\n[wear]\n" + lines
