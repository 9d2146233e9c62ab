"""Zip archives a user hands pztsim (an FMU, an SSP archive): checked before anything reads or unpacks them.

An archive is refused (UserError naming the file and the entry) when an entry could land outside the folder it
is unpacked into (an absolute name, a ``..`` part, a symbolic link: OSP libcosim unpacks SSP archives itself and
followed ``../`` names), when it has more than MAX_ENTRIES entries, or when it unpacks to more than
MAX_UNPACKED_BYTES (a 2.5 MB zip bomb inflated to 1.5 GB in memory and on disk).  The sizes are the entries'
declared ones: Python's zipfile never reads past them (a lying header fails its CRC check), and the hosts' own
unpackers are only reached after this check.  An XML document read into memory (modelDescription.xml,
SystemStructure.ssd, a .ssv) is bounded by MAX_DOCUMENT_BYTES.
"""

from __future__ import annotations

import re
import shutil
import stat
import zipfile
from pathlib import Path

from .checks import shown
from .errors import UserError

MAX_ENTRIES = 10_000
MAX_UNPACKED_BYTES = 256 * 2 ** 20  # the project's FMUs unpack to 1-4 MB, an exported SSP to 15 MB
MAX_DOCUMENT_BYTES = 16 * 2 ** 20  # the largest modelDescription.xml here is 40 kB
_DRIVE = re.compile(r"^[A-Za-z]:")


def _unsafe(name: str) -> str | None:
    """Why the entry ``name`` could be unpacked outside its folder, or None."""
    if "\0" in name:
        return "a NUL character in its name"
    if name.startswith(("/", "\\")) or _DRIVE.match(name):
        return "an absolute path"
    if ".." in re.split(r"[/\\]", name):
        return "a '..' part"
    return None


def check_archive(path, what: str = "FMU") -> list[zipfile.ZipInfo]:
    """The entries of the zip archive ``path`` (a ``what``), refused (UserError) unless every entry unpacks
    inside the archive's folder and the whole archive within the bounds above."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise UserError(f"{what} {path}: not a readable zip archive ({' '.join(str(exc).split())[:200]})") from None
    if len(infos) > MAX_ENTRIES:
        raise UserError(f"{what} {path}: expected at most {MAX_ENTRIES} entries, got {len(infos)}")
    total = 0
    for info in infos:
        why = _unsafe(info.filename)
        if why is None and stat.S_ISLNK(info.external_attr >> 16):
            why = "a symbolic link"
        if why:
            raise UserError(f"{what} {path}: entry {shown(info.filename)} has {why}: expected entries that unpack "
                            "inside the archive's folder")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        raise UserError(f"{what} {path}: unpacks to {total / 2 ** 20:.0f} MB, expected at most "
                        f"{MAX_UNPACKED_BYTES // 2 ** 20} MB")
    return infos


def check_document(info: zipfile.ZipInfo, path, what: str = "FMU") -> None:
    """Refuse (UserError) an XML document entry larger than MAX_DOCUMENT_BYTES before it is read."""
    if info.file_size > MAX_DOCUMENT_BYTES:
        raise UserError(f"{what} {path}: {shown(info.filename)} is {info.file_size / 2 ** 20:.0f} MB, expected an "
                        f"XML document of at most {MAX_DOCUMENT_BYTES // 2 ** 20} MB")


def read_document(z: zipfile.ZipFile, name: str, path, what: str = "FMU") -> bytes:
    """The entry ``name`` of the open archive ``z`` (of ``path``), at most MAX_DOCUMENT_BYTES (UserError);
    KeyError when there is no such entry."""
    check_document(z.getinfo(name), path, what)
    return z.read(name)


def copy_entry(z: zipfile.ZipFile, name: str, target: Path) -> Path:
    """Write the entry ``name`` of ``z`` to the file ``target`` in chunks (never the whole entry in memory)."""
    with z.open(name) as src, open(target, "wb") as dst:
        shutil.copyfileobj(src, dst, 2 ** 20)
    return target
