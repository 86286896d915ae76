"""Reading a text input file (a config, a participant, questionnaire answers) so that a bad
one is one line, never a traceback."""

from __future__ import annotations

from pathlib import Path

from fourarm.errors import ConfigError


def read_text(path: str | Path, what: str, kind: str) -> str:
    """The UTF-8 text (a leading BOM dropped) of the file at ``path``; ConfigError naming
    ``what`` (e.g. ``--config x.toml``) when it is a folder, unreadable, binary (a NUL byte)
    or not UTF-8. ``kind`` names the expected content (``TOML``, ``a CSV table``)."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what}: is a folder; give a {kind} file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what}: cannot read ({exc.strerror or exc})") from None
    if b"\x00" in raw:
        raise ConfigError(f"{what}: a binary file, not {kind}")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what}: not UTF-8 text (byte {exc.start})") from None
