"""Reading the text of motion-capture files: ``.xz`` transparently, Latin-1, any line ending.

The shared data are xz-compressed; HDM05 AMC headers carry a Latin-1 byte (0xFC) that is not
valid UTF-8; line endings are CRLF, LF or mixed within one file. Every reader goes through
:func:`read_lines`, which handles all three.
"""

from __future__ import annotations

import lzma
from pathlib import Path


def read_text(path: str | Path) -> str:
    """The whole file as text, ``\\r\\n`` and lone ``\\r`` turned into ``\\n``.

    ``path`` ending in ``.xz`` is decompressed. Bytes are decoded as Latin-1, which never fails and
    keeps every ASCII character (all the numbers and keywords of ASF/AMC/BVH) unchanged.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file (mocap files are read in place, e.g. from ../shared/data/mocap)")
    raw = lzma.decompress(path.read_bytes()) if path.suffix == ".xz" else path.read_bytes()
    return raw.decode("latin-1").replace("\r\n", "\n").replace("\r", "\n")


def read_lines(path: str | Path) -> list[str]:
    """Lines of the file (see :func:`read_text`), without line terminators."""
    return read_text(path).split("\n")


def stem(path: str | Path) -> str:
    """File name without ``.xz`` and without the format extension: ``01_01.amc.xz`` → ``01_01``."""
    name = Path(path).name
    if name.endswith(".xz"):
        name = name[:-3]
    return name.rsplit(".", 1)[0] if "." in name else name


def format_suffix(path: str | Path) -> str:
    """Lower-case format extension without ``.xz``: ``x.AMC.xz`` → ``.amc``."""
    name = Path(path).name
    if name.lower().endswith(".xz"):
        name = name[:-3]
    return Path(name).suffix.lower()
