"""Build every FMU of the project with pythonfmu, then complete its modelDescription.xml
(pztsim/fmu/model_description.py: units, ModelStructure, capabilities, the DefaultExperiment), isolate its
packages, put the status shim in front of pythonfmu's binaries and give it a content GUID.
Then fmpy's validation must report no problem, or the build fails.

pythonfmu runs in a subprocess: importing a slave script into this process would make a later FMU
instance in the same process run that imported source instead of the packaged copy.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from ..atomic import atomic_file
from ..errors import BuildError, UserError
from .model_description import TOOL_NAME, annotate, complete_model_description, mark_missing_shim, output_dependencies
from . import sources
from .documentation import DOC_ENTRY, index_html, script_docstring
from ..registry import FMUS as REGISTRY

ROOT = sources.CHECKOUT  # the source checkout (where benchmarks/ and experiments/ are)


def __getattr__(name):
    if name == "DEFAULT_OUT":  # computed when asked: the per-user cache folder of the current sources
        return sources.default_fmu_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class FmuSpec:
    name: str  # = the slave class name = the model identifier
    script: Path  # the slave facade
    packages: tuple[Path, ...]  # helper packages bundled as project files
    digest: str = ""  # of its sources and the builder (sources.fmu_digest); recorded in the FMU


# every project FMU's build (its files where they are installed, its digest), from the one registry,
# pztsim/registry.py FMUS: the list of FMUs is written there only
BUILDS = {name: FmuSpec(name, sources.project_file(f.script), tuple(sources.project_file(p) for p in f.packages),
                      sources.fmu_digest(f.script, f.packages)) for name, f in REGISTRY.items()}

ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can hold: no build time in the archive
BUNDLED = ("fmu_common", "pztctl", "pztstage_model")  # the project's packages, renamed per FMU (see below)
_GUID_RE = re.compile(rb'guid="[^"]*"')
# the GUID again, for the status shim's check of fmi2Instantiate's fmuGUID: hosts need not unpack
# modelDescription.xml (fmpy.simulate_fmu unpacks resources/ and the platform's binaries only)
GUID_RESOURCE = "resources/fmu_guid.txt"
# the names of modelDescription.xml's LogCategories, one per line: the shim refuses any other in
# fmi2SetDebugLogging (it reads resources/, as for the GUID)
CATEGORIES_RESOURCE = "resources/log_categories.txt"
_IMPORT_RE = re.compile(r"(?m)^(\s*)(from|import)(\s+)(" + "|".join(BUNDLED) + r")(?=[\s.])")


def content_guid(entries: dict) -> str:
    """The GUID of an FMU: a hash of every entry of the archive, with modelDescription.xml's own guid blanked.

    Two builds of the same sources give the same GUID; any change of a file gives another one.  The copy of
    the GUID in GUID_RESOURCE is hashed as empty."""
    import hashlib
    import uuid

    h = hashlib.sha256()
    for name in sorted(entries):
        data = entries[name]
        if name == "modelDescription.xml":
            data = _GUID_RE.sub(b'guid=""', data, count=1)
        elif name == GUID_RESOURCE:
            data = b""
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"


def isolate_packages(entries: dict, name: str) -> dict:
    """Rename the project's packages inside resources/ to names of this FMU's own (``pztctl`` becomes
    ``pztctl_<name>_<hash>``), rewriting the imports of every bundled script.

    Python modules are shared by everything in one process: with the plain names, the first FMU loaded
    serves its ``pztctl`` to every later one, and when its unpacked folder is deleted (fmpy.simulate_fmu
    does) a later FMU's import of a module it has not loaded yet fails.  With names of their own the
    FMUs are independent of each other and of the project's packages in the importing process.

    The slave script's own module gets such a name too (``resources/<module>.py`` and slavemodule.txt): two
    builds of one FMU name from different sources (your controller before and after an edit, loaded in one
    notebook) never run each other's code."""
    import hashlib

    h = hashlib.sha256(name.encode())
    for n in sorted(entries):
        if n.startswith("resources/"):
            h.update(n.encode() + b"\0" + entries[n])
    tag = f"{name}_{h.hexdigest()[:10]}"
    rename = {pkg: f"{pkg}_{tag}" for pkg in BUNDLED}
    module = entries.get("resources/slavemodule.txt", b"").decode("utf-8").strip()
    out = {}
    for n, data in entries.items():
        parts = n.split("/")
        if len(parts) > 2 and parts[0] == "resources" and parts[1] in rename:
            parts[1] = rename[parts[1]]
        if module and n == f"resources/{module}.py":
            parts[1] = f"{tag}.py"
        if module and n == "resources/slavemodule.txt":
            data = tag.encode("utf-8")
        if n.endswith(".py") and parts[0] == "resources" and (len(parts) == 2 or parts[1] != "pythonfmu"):
            text = data.decode("utf-8")
            text = _IMPORT_RE.sub(lambda m: f"{m.group(1)}{m.group(2)}{m.group(3)}{rename[m.group(4)]}", text)
            data = text.encode("utf-8")
        out["/".join(parts)] = data
    return out


def _keep(name: str) -> bool:
    """Only what an FMU needs: no byte code caches, not the shim's C source (fmu_common/native/)."""
    parts = name.split("/")
    return not ("__pycache__" in parts or name.endswith(".pyc") or name.startswith("resources/fmu_common/native/"))


def finish_archive(built: Path, md: bytes, name: str, allow_missing_shim: bool = False, docstring: str = "") -> dict:
    """The entries of the final FMU: pythonfmu's archive with our modelDescription.xml, isolated packages,
    the status shim in front of pythonfmu's binary of every platform (pztsim/fmu/native.py),
    documentation/index.html (pztsim/fmu/documentation.py, from the final modelDescription.xml and the slave
    script's ``docstring``), and a content GUID.

    The host's platform (linux64) must have its shim: without a compiler the build fails (native.ShimError);
    with ``allow_missing_shim`` it keeps pythonfmu's binary alone and the FMU is marked (a missingShim vendor
    annotation) so that ``pztsim validate`` refuses it.  A cross-compiled platform (win64) without its
    compiler is left out of the FMU (native.OPTIONAL_PLATFORMS): an FMU never carries pythonfmu's binary
    without the shim in front of it, and a host of that platform finds no binary, a clear refusal."""
    from . import native

    with zipfile.ZipFile(built) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist() if not i.is_dir() and _keep(i.filename)}
    entries["modelDescription.xml"] = md
    entries = isolate_packages(entries, name)
    for platform in native.platforms_without_compiler(native.platforms_of(entries, name)):
        if platform in native.OPTIONAL_PLATFORMS:
            entries = {n: d for n, d in entries.items() if not n.startswith(f"binaries/{platform}/")}
    missing = []
    for platform, shim in native.shims_for(native.platforms_of(entries, name), allow_missing_shim).items():
        suffix = native.TARGETS[platform].suffix
        so = f"binaries/{platform}/{name}{suffix}"
        if shim is None:
            missing.append(platform)
            continue
        entries[f"binaries/{platform}/{name}{native.PYTHONFMU_INFIX}{suffix}"] = entries[so]
        entries[so] = shim
    md = _GUID_RE.sub(b'guid=""', entries["modelDescription.xml"], count=1)
    if missing:
        md = mark_missing_shim(md, missing)
    entries["modelDescription.xml"] = md
    entries[DOC_ENTRY] = index_html(md, docstring)  # before the GUID: the hash covers the page
    entries[CATEGORIES_RESOURCE] = "".join(f"{c.get('name')}\n" for c in ET.fromstring(md).iter("Category")).encode()
    entries[GUID_RESOURCE] = b""
    guid = content_guid(entries)
    entries["modelDescription.xml"] = md.replace(b'guid=""', f'guid="{guid}"'.encode(), 1)
    entries[GUID_RESOURCE] = guid.encode()
    return entries


def write_archive(path: Path, entries: dict) -> None:
    """A zip with fixed timestamps, mode 0644 and sorted entries: the same entries give the same bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for n in sorted(entries):
            info = zipfile.ZipInfo(n, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3
            info.external_attr = (0o100644 << 16)
            z.writestr(info, entries[n], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)


def build_one(spec: FmuSpec, out_dir: Path, allow_missing_shim: bool = False) -> Path:
    """Build spec into out_dir/<name>.fmu (atomically: a failed build leaves the old file alone).

    ``allow_missing_shim``: see finish_archive."""
    for src in [spec.script, *spec.packages]:
        if not src.exists():
            raise BuildError(f"{spec.name}: source {src} is missing (an incomplete installation of pztsim)")
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"pztsim_build_{spec.name}_") as tmp:
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(spec.script), "-d", tmp,
               "--no-external-tool", "--handle-state", *map(str, spec.packages)]
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        built = Path(tmp) / f"{spec.name}.fmu"
        if proc.returncode != 0 or not built.exists():
            raise BuildError(f"{spec.name}: pythonfmu build failed:\n{proc.stdout}{proc.stderr}".rstrip())
        with zipfile.ZipFile(built) as z:
            md = z.read("modelDescription.xml")
        md = complete_model_description(md, output_dependencies(spec.script), spec.name)
        if spec.digest:
            md = annotate(md, sources=spec.digest)
        entries = finish_archive(built, md, spec.name, allow_missing_shim, script_docstring(spec.script))
        built = Path(tmp) / "final" / f"{spec.name}.fmu"
        built.parent.mkdir()
        write_archive(built, entries)
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(built))
        if problems:
            raise BuildError(f"{spec.name}: fmpy validate reports: " + "; ".join(problems))
        target = out_dir / f"{spec.name}.fmu"
        with atomic_file(target) as staged:
            shutil.copyfile(built, staged)
    return target


def build_all(out_dir: Path | None = None, names=None, progress=None, allow_missing_shim: bool = False) -> list[Path]:
    out_dir = Path(out_dir) if out_dir is not None else sources.default_fmu_dir()
    specs = [BUILDS[n] for n in (names or BUILDS)]
    built = []
    for spec in specs:
        built.append(build_one(spec, Path(out_dir), allow_missing_shim))
        if progress:
            progress(spec.name)
    return built


def built_from(fmu: Path) -> str | None:
    """The source digest an FMU records (``VendorAnnotations/Tool[@name="pztsim"]/Build sources``), or None."""
    try:
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None
    build = root.find(f"VendorAnnotations/Tool[@name='{TOOL_NAME}']/Build")
    return build.get("sources") if build is not None else None


def is_stale(spec: FmuSpec, fmu: Path) -> bool:
    """Missing, or built from other sources (or by another builder, Python or pythonfmu) than these: the
    digest it records is not ``spec.digest``.  The file's age does not matter: a prebuilt FMU of the same
    sources is current wherever it lies."""
    return not fmu.exists() or built_from(fmu) != spec.digest or not _intact(fmu)


_INTACT: dict = {}  # (path, mtime_ns, size) -> bool: each file's CRCs read once per process (~8 ms an FMU)


def _intact(fmu: Path) -> bool:
    """Every entry of the archive reads back with its CRC (a byte flipped in a cached FMU: rebuilt, not refused
    later as a binary that does not load)."""
    try:
        st = fmu.stat()
        key = (str(fmu.resolve()), st.st_mtime_ns, st.st_size)
        if key not in _INTACT:
            with zipfile.ZipFile(fmu) as z:
                _INTACT[key] = z.testzip() is None
        return _INTACT[key]
    except (OSError, zipfile.BadZipFile, ValueError, EOFError, zlib.error):
        return False


def ensure_built(names, out_dir: Path | None = None, log=None) -> dict[str, Path]:
    """Build the named project FMUs that are missing or not built from the current sources into ``out_dir``
    (default: the per-user cache, sources.default_fmu_dir); return their paths."""
    out_dir = Path(out_dir) if out_dir is not None else sources.default_fmu_dir()
    paths = {}
    for name in names:
        spec = BUILDS[name]
        fmu = Path(out_dir) / f"{name}.fmu"
        if is_stale(spec, fmu):
            if log:
                why = "missing" if not fmu.exists() else "damaged" if not _intact(fmu) else "built from other sources"
                log(f"building {name}.fmu into {out_dir} ({why})")
            build_one(spec, Path(out_dir))
        paths[name] = fmu
    return paths


def build_script(script, out_dir) -> Path:
    """Build a user's own pythonfmu slave script (no project packages) into ``out_dir/<class>.fmu`` with this
    project's build (units from the descriptions, OUTPUT_DEPENDENCIES, the status shim, a content GUID)."""
    script = Path(script).resolve()
    if script.suffix != ".py" or not script.is_file():
        raise UserError(f"{script}: expected a pythonfmu slave script (a .py file)")
    _check_slave_script(script)
    return build_one(FmuSpec(script.stem, script, ()), Path(out_dir))


def _check_slave_script(script: Path):
    """The user's mistakes a pythonfmu build would report as its own traceback, refused in one line: a file that
    is not UTF-8 Python, a syntax error, no class ``<file stem>(...Fmi2Slave)`` (pythonfmu names the FMU after the
    class, and looks for the one named like the file)."""
    import ast

    try:
        tree = ast.parse(script.read_bytes(), filename=str(script))
    except (SyntaxError, ValueError) as exc:  # ValueError: NUL bytes
        where = f" (line {exc.lineno})" if getattr(exc, "lineno", None) else ""
        raise UserError(f"{script}: not a Python script{where}: {str(exc).splitlines()[0][:200]}") from None
    slaves = [n.name for n in tree.body if isinstance(n, ast.ClassDef) and any(
        (b.attr if isinstance(b, ast.Attribute) else getattr(b, "id", "")) == "Fmi2Slave" for b in n.bases)]
    if not slaves:
        raise UserError(f"{script}: expected a pythonfmu slave: a class deriving from Fmi2Slave (pztsim new-controller "
                        "writes one)")
