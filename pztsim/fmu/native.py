"""The FMUs' native part: the status shim (fmu_common/native/fmi2_status_shim.c) compiled for each platform
whose pythonfmu binary an FMU carries.

pythonfmu 0.7 puts its generic binary under ``binaries/linux64/<id>.so`` and ``binaries/win64/<id>.dll``.
``pztsim build`` renames each to ``<id>.pythonfmu.so|.dll`` and puts the shim compiled for that platform
in its place (docs/other_tools.md says what the shim does).  The shim is not optional: every platform
the FMU carries a binary for has the shim, compiled by a compiler that targets it, and its output is
checked (an x86-64 ELF shared object for linux64, an x86-64 PE DLL for win64, exporting the FMI functions)
so that a compiler for another platform cannot put its binary in the wrong folder.  Without a linux64
compiler the build fails (``ShimError``), unless the caller allows it explicitly: then linux64 keeps
pythonfmu's binary alone and the FMU is marked (``VendorAnnotations/Tool[@name="pztsim"]/Build missingShim``),
which ``pztsim validate`` refuses.  Without the win64 cross compiler the FMU has no win64 binary at all
(``OPTIONAL_PLATFORMS``; Windows hosts then find none and say so) rather than pythonfmu's without the shim.

Compilers, first that exists wins: linux64 ``$CC``, ``cc``, ``gcc``, ``x86_64-linux-gnu-gcc``; win64
``$PZTSIM_CC_WIN64``, ``x86_64-w64-mingw32-gcc`` (Debian: ``apt-get install mingw-w64``).

The linux64 shim records the shared libpython of the Python running the build (when it has one), as the
second place where it looks for a Python (after ``PZTSIM_LIBPYTHON``, before the standard library
search).  Outputs are byte-reproducible: fixed flags, stripped, no timestamp in the PE header, compiled
from a copy named ``shim.c`` in a scratch folder.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import BuildError
from .sources import project_file

SHIM_SOURCE = project_file("fmu_common/native/fmi2_status_shim.c")
SHIM_MARK = b"fmi2_status_shim"  # a string every shim binary holds (its log messages name it)
PYTHONFMU_INFIX = ".pythonfmu"  # pythonfmu's binary, renamed: binaries/<platform>/<id>.pythonfmu.<ext>
FMI_EXPORTS = ("fmi2Instantiate", "fmi2FreeInstance", "fmi2DoStep", "fmi2GetReal", "fmi2SetReal",
               "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")


class ShimError(BuildError):
    """The shim cannot be compiled for a platform the FMU needs it for."""


@dataclass(frozen=True)
class Target:
    platform: str  # the FMI platform folder: linux64, win64
    suffix: str  # the binary's extension
    compilers: tuple[str, ...]  # environment variables (``$NAME``) or program names, in order
    flags: tuple[str, ...]
    libs: tuple[str, ...]
    install_hint: str


TARGETS = {
    "linux64": Target("linux64", ".so", ("$CC", "cc", "gcc", "x86_64-linux-gnu-gcc"),
                      ("-O2", "-std=gnu99", "-shared", "-fPIC", "-fvisibility=hidden", "-s"),
                      ("-ldl", "-lpthread"), "a C compiler for x86-64 Linux (Debian: apt-get install gcc)"),
    "win64": Target("win64", ".dll", ("$PZTSIM_CC_WIN64", "x86_64-w64-mingw32-gcc"),
                    ("-O2", "-std=gnu99", "-shared", "-s", "-static-libgcc", "-Wl,--no-insert-timestamp"),
                    (), "the MinGW-w64 cross compiler (Debian: apt-get install mingw-w64)"),
}


def build_libpython() -> str:
    """The shared libpython of the Python running this build, or "" when it has none."""
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    if not libdir or not soname or not soname.startswith("libpython") or ".so" not in soname:
        return ""
    path = Path(libdir) / soname
    return str(path) if path.is_file() else ""


def _compiler_candidates(target: Target) -> list[str]:
    found = []
    for name in target.compilers:
        if name.startswith("$"):
            name = os.environ.get(name[1:], "")
            if not name:
                continue
        path = shutil.which(name)
        if path and path not in found:
            found.append(path)
    return found


def check_binary(platform: str, data: bytes) -> str | None:
    """Why ``data`` is not a shim for ``platform`` (None when it is one)."""
    if platform == "linux64":
        # ELF magic, ELFCLASS64, little endian, e_type ET_DYN (3), e_machine EM_X86_64 (62)
        if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
            return "not a 64-bit little-endian ELF file"
        if int.from_bytes(data[16:18], "little") != 3 or int.from_bytes(data[18:20], "little") != 62:
            return "not an x86-64 ELF shared object"
    elif platform == "win64":
        if data[:2] != b"MZ":
            return "not a PE file"
        pe = int.from_bytes(data[0x3C:0x40], "little")
        if data[pe:pe + 4] != b"PE\0\0" or int.from_bytes(data[pe + 4:pe + 6], "little") != 0x8664:
            return "not an x86-64 PE file"
        if not int.from_bytes(data[pe + 22:pe + 24], "little") & 0x2000:
            return "not a DLL"
    else:
        return f"unknown platform {platform!r}"
    missing = [name for name in FMI_EXPORTS if name.encode() not in data]
    if missing:
        return f"does not export {missing}"
    if SHIM_MARK not in data:
        return "not the status shim"
    return None


_CACHE: dict[tuple, bytes] = {}


def compile_shim(platform: str) -> bytes:
    """The shim compiled for ``platform`` (cached per process and source); raises ShimError."""
    target = TARGETS.get(platform)
    if target is None:
        raise ShimError(f"no status shim for platform {platform!r}: pztsim builds it for {sorted(TARGETS)}")
    source = SHIM_SOURCE.read_bytes()
    defines = []
    if platform == "linux64":
        lib = build_libpython()
        defines.append("-DPZTSIM_BUILD_LIBPYTHON=" + _c_string(lib))
    compilers = _compiler_candidates(target)
    if not compilers:
        raise ShimError(f"cannot build the {platform} status shim: no compiler found (looked for "
                        f"{', '.join(target.compilers)}); install {target.install_hint}, or build with "
                        "--allow-missing-shim for FMUs that pztsim validate refuses")
    key = (platform, hashlib.sha256(source).hexdigest(), tuple(defines), compilers[0])
    if key in _CACHE:
        return _CACHE[key]
    problems = []
    with tempfile.TemporaryDirectory(prefix=f"pztsim_shim_{platform}_") as tmp:
        (Path(tmp) / "shim.c").write_bytes(source)
        out = f"shim{target.suffix}"
        for cc in compilers:
            proc = subprocess.run([cc, *target.flags, *defines, "-o", out, "shim.c", *target.libs], cwd=tmp,
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                problems.append(f"{cc}: {proc.stderr.strip()[-2000:]}")
                continue
            data = (Path(tmp) / out).read_bytes()
            why = check_binary(platform, data)
            if why is not None:
                problems.append(f"{cc} made a binary that is {why}")
                continue
            _CACHE[key] = data
            return data
    raise ShimError(f"cannot build the {platform} status shim from {SHIM_SOURCE}: " + "; ".join(problems))


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


# cross-compiled platforms: an FMU built where their compiler is missing leaves them out (pztsim/fmu/build.py)
OPTIONAL_PLATFORMS = ("win64",)


def platforms_without_compiler(platforms) -> list[str]:
    """The platforms among ``platforms`` for which no compiler is found here."""
    return [p for p in platforms if p in TARGETS and not _compiler_candidates(TARGETS[p])]


def shims_for(platforms, allow_missing: bool = False) -> dict[str, bytes | None]:
    """{platform: shim bytes} for each platform; None for a platform without a compiler when
    ``allow_missing`` (otherwise its ShimError propagates)."""
    shims = {}
    for platform in platforms:
        try:
            shims[platform] = compile_shim(platform)
        except ShimError:
            if not allow_missing:
                raise
            shims[platform] = None
    return shims


def platforms_of(entries: dict, identifier: str) -> list[str]:
    """The platforms for which the archive ``entries`` hold the model's binary."""
    found = []
    for name in sorted(entries):
        parts = name.split("/")
        if len(parts) == 3 and parts[0] == "binaries" and parts[2] in (f"{identifier}.so", f"{identifier}.dll",
                                                                        f"{identifier}.dylib"):
            found.append(parts[1])
    return found


def shim_problems(names, read, identifier: str) -> list[str]:
    """validate's check of an archive's binaries: every platform's ``<id>.<ext>`` is the status shim for
    that platform, with pythonfmu's binary next to it.  ``names``: the archive's entries; ``read(name)``
    its bytes."""
    problems = []
    entries = dict.fromkeys(names)
    for platform in platforms_of(entries, identifier):
        suffix = TARGETS[platform].suffix if platform in TARGETS else ""
        binary = f"binaries/{platform}/{identifier}{suffix}"
        if binary not in entries:
            problems.append(f"{platform}: no status shim for this platform (pztsim builds linux64 and win64)")
            continue
        why = check_binary(platform, read(binary))
        if why is not None:
            problems.append(f"{binary} is {why}: built without the status shim (refuses misuse, brings its own "
                            "Python; docs/other_tools.md)")
        elif f"binaries/{platform}/{identifier}{PYTHONFMU_INFIX}{suffix}" not in entries:
            problems.append(f"{binary}: pythonfmu's binary {identifier}{PYTHONFMU_INFIX}{suffix} is missing next "
                            "to the shim")
    return problems
