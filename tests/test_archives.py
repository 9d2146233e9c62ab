"""Archives a user hands pztsim (an SSP archive to run-ssp, an FMU to run, validate or fmu-tables) are checked before
any master reads or unpacks them (pztsim/archive.py, pztsim/ssp/run.py), and what is left of the third hostile-input
hunt (2026-12-25): each refusal is exit 2 and one line, nothing written outside --out.

Before these checks, OSP libcosim unpacked `../` entries of an SSP archive outside its folder (exit 0), a 2.5 MB
archive inflated to 3.2 GB of memory, an unknown or mistyped parameter binding ran with the FMU's start value
(libcosim, ecospy: exit 0), and malformed bindings or connections were tracebacks."""

import re
import stat
import zipfile
from pathlib import Path

import pytest

import pztsim
from conftest import ROOT
from pztsim.archive import MAX_UNPACKED_BYTES, check_archive
from pztsim.cli import main
from pztsim.errors import UserError

X5 = ROOT / "scenarios" / "x_cubic_5mms.toml"


def _one_line_exit_2(capsys, argv, *words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and len(err) < 2000, err
    for w in words:
        assert w in err, err
    return err


def _copy(src: Path, dst: Path, *, add=(), replace=None, drop=()):
    """``src`` rewritten to ``dst``: entries in ``drop`` left out, ``replace(name, data)`` applied to each, then
    ``add`` ((ZipInfo or name, data) pairs) appended."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            data = zin.read(info.filename)
            zout.writestr(info, replace(info.filename, data) if replace else data)
        for info, data in add:
            zout.writestr(info, data)
    return dst


@pytest.fixture(scope="module")
def ssp(project_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("archives") / "x5_fat.ssp"
    assert main(["export-ssp", str(X5), "--label", "fat", "--out", str(out), "--fmu-dir", str(project_fmus)]) == 0
    return out


def _symlink(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


@pytest.mark.fmu
@pytest.mark.parametrize("tool", ["libcosim", "fmpy"])
@pytest.mark.parametrize("case, entry, why", [
    ("parent", "../pztsim_escaped.txt", "has a '..' part"),
    ("deep", "resources/../../../pztsim_escaped.txt", "has a '..' part"),
    ("absolute", "/tmp/pztsim_escaped_absolute.txt", "has an absolute path"),
    ("backslash", "..\\pztsim_escaped.txt", "has a '..' part"),
    ("link", None, "has a symbolic link"),
])
def test_an_archive_entry_that_would_unpack_outside_is_refused(ssp, tmp_path, capsys, tool, case, entry, why):
    add = [(_symlink("resources/link"), "/etc")] if entry is None else [(entry, "escaped")]
    bad = _copy(ssp, tmp_path / f"{case}.ssp", add=add)
    out = tmp_path / "out.csv"
    _one_line_exit_2(capsys, ["run-ssp", str(bad), "--with", tool, "--observe", "plant.x_true", "--steps", "5",
                              "--out", str(out)], why, "expected entries that unpack inside the archive's folder")
    assert not out.exists()
    # libcosim unpacks into a folder of the system's temporary folder: '..' reached it (the hunt wrote /tmp/...)
    escaped = [Path("/tmp/pztsim_escaped.txt"), Path("/pztsim_escaped.txt"), Path("/tmp/pztsim_escaped_absolute.txt")]
    assert not list(tmp_path.rglob("pztsim_escaped*")) and not any(p.exists() for p in escaped)


def test_a_zip_bomb_is_refused_by_its_declared_size_before_it_is_read(tmp_path, capsys):
    """A 1 MB entry of zeros declared, deflated to 1 kB, 300 times: 300 MB unpacked, refused from the headers alone
    (the check reads no entry)."""
    bomb = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        for i in range(300):
            z.writestr(f"resources/zero{i}.bin", bytes(2 ** 20))
    assert bomb.stat().st_size < 2 ** 20 < MAX_UNPACKED_BYTES < 300 * 2 ** 20
    with pytest.raises(UserError, match=r"unpacks to 300 MB, expected at most 256 MB"):
        check_archive(bomb)
    assert main(["validate", str(bomb)]) == 1  # validate's FAIL line names the problem
    assert "unpacks to 300 MB, expected at most 256 MB" in capsys.readouterr().out
    _one_line_exit_2(capsys, ["fmu-tables", str(bomb)], "unpacks to 300 MB, expected at most 256 MB")


@pytest.mark.fmu
def test_an_xml_document_over_its_bound_is_not_read(project_fmus, tmp_path, capsys):
    big = tmp_path / "big.fmu"
    with zipfile.ZipFile(big, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", b"<a>" + b" " * (17 * 2 ** 20) + b"</a>")
    scn = tmp_path / "s.toml"
    scn.write_text(X5.read_text().replace('fmu = "PIDController"', f'fmu = "{big}"', 1))
    _one_line_exit_2(capsys, ["run", str(scn), "--no-plots", "--no-progress", "--out", str(tmp_path / "r"),
                              "--fmu-dir", str(project_fmus)],
                     "modelDescription.xml' is 17 MB, expected an XML document of at most 16 MB")


def _ssv(text: bytes, old: bytes, new: bytes) -> bytes:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.fmu
@pytest.mark.parametrize("tool", ["libcosim", "fmpy"])
@pytest.mark.parametrize("old, new, said", [
    (b'name="M"', b'name="NoSuch"', "parameter binding 'NoSuch' (ssv:Real): expected a parameter of the FMU of type "
                                    "Real, got no such variable"),
    (b'<ssv:Real value="0.1425" />', b'<ssv:String value="0.1425" />',
     "parameter binding 'M' (ssv:String): expected a parameter of the FMU of type String, got a parameter Real"),
    (b'<ssv:Real value="0.1425" />', b'<ssv:Real value="abc" />',
     "parameter 'M': expected a value attribute that reads as a finite number, got 'abc'"),
    (b'<ssv:Real value="0.1425" />', b'<ssv:Real />', "expected a value attribute that reads as a finite number"),
    (b'<ssv:Real value="0.1425" />', b'', "expected a named ssv:Parameter holding one ssv:Real"),
    (b'<ssv:Real value="0.1425" />', b'<Real value="0.1425" />', "expected a named ssv:Parameter holding one"),
])
def test_a_parameter_binding_a_master_would_misread_is_refused(ssp, tmp_path, capsys, tool, old, new, said):
    bad = _copy(ssp, tmp_path / "bad.ssp",
                replace=lambda n, d: _ssv(d, old, new) if n == "resources/plant.ssv" else d)
    _one_line_exit_2(capsys, ["run-ssp", str(bad), "--with", tool, "--observe", "plant.x_true", "--steps", "5",
                              "--out", str(tmp_path / "o.csv")], "element 'plant'", said)


@pytest.mark.fmu
def test_a_connection_or_element_the_ssd_does_not_declare_is_refused(ssp, tmp_path, capsys):
    ssd = "SystemStructure.ssd"
    for old, new, said in [
        (b'startElement="trajectory" startConnector="x_ref"', b'startElement="trajectory" startConnector="nope"',
         "ssd:Connection startElement 'trajectory' startConnector 'nope': expected a connector the .ssd declares"),
        (b'<ssd:Component name="fat"', b'<ssd:Component name="plant"', "ssd:Component 'plant': expected a unique"),
    ]:
        bad = _copy(ssp, tmp_path / "bad.ssp", replace=lambda n, d: _ssv(d, old, new) if n == ssd else d)
        _one_line_exit_2(capsys, ["run-ssp", str(bad), "--with", "fmpy", "--observe", "plant.x_true", "--steps", "5",
                                  "--out", str(tmp_path / "o.csv")], said)


@pytest.mark.fmu
def test_run_ssp_never_writes_over_its_archive(ssp, tmp_path, capsys):
    copy = _copy(ssp, tmp_path / "self.ssp")
    before = copy.read_bytes()
    _one_line_exit_2(capsys, ["run-ssp", str(copy), "--with", "fmpy", "--observe", "plant.x_true", "--steps", "5",
                              "--out", str(copy)], "is the archive given to run; expected another file")
    _one_line_exit_2(capsys, ["run-ssp", str(copy), "--with", "fmpy", "--observe", "plant.x_true", "--observe",
                              "plant.x_true", "--steps", "5", "--out", str(tmp_path / "o.csv")],
                     "given more than once")
    assert copy.read_bytes() == before and not (tmp_path / "o.csv").exists()


# --- the rest of the hunt ------------------------------------------------------------------------------------

def test_an_integer_beyond_64_bits_is_refused_not_a_traceback(tmp_path, capsys):
    """TOML's integers are 64-bit; tomllib reads any size, and 1e400 as an int overflowed every float check
    (OverflowError); beyond 4300 digits Python's int() refused it with a ValueError."""
    for digits in (400, 5000):
        path = tmp_path / f"big{digits}.toml"
        text = X5.read_text()
        assert 'preset = "x"\n' in text.split("[plant]")[1].split("[")[0]
        path.write_text(text.replace('preset = "x"\n', f'preset = "x"\nM = 1{"0" * digits}\n', 1))
        _one_line_exit_2(capsys, ["run", str(path), "--no-plots", "--out", str(tmp_path / "r")],
                         "expected integers of TOML's 64 bits" if digits > 4300 else
                         "plant.M: expected an integer of TOML's 64 bits (-2^63 .. 2^63 - 1)")
        _one_line_exit_2(capsys, ["run", str(X5), "--set", f"run.delay_steps=1{'0' * digits}", "--no-plots", "--out",
                                  str(tmp_path / "r")], "--set: run.delay_steps: expected an integer of TOML's 64 bits")
    scn = pztsim.load_scenario(X5)
    with pytest.raises(pztsim.ScenarioError, match=r"\[plant\] M: expected a finite number \(SI\), got an integer of "
                                                   r"1329 bits"):
        scn.with_overrides(plant={"M": 10 ** 400})
    with pytest.raises(pztsim.ScenarioError, match=r"\[run\] delay_steps: expected a whole number >= 0"):
        scn.with_overrides(run={"delay_steps": 10 ** 30})
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("call, said", [
    (lambda s: pztsim.load_scenario(5), "scenario 5: expected a file path or the name of a bundled scenario"),
    (lambda s: pztsim.run(None), "scenario None: expected a file path"),
    (lambda s: pztsim.run(s, fmu_dir=5), r"run\(fmu_dir=...\): expected a folder path"),
    (lambda s: pztsim.run(s, out=5), r"run\(out=...\): expected a folder path"),
    (lambda s: pztsim.run(s, progress=5), r"run\(progress=...\): expected a callable or None"),
    (lambda s: pztsim.run(s, build="no"), r"run\(build=...\): expected True or False"),
    (lambda s: pztsim.run(s, backend="bogus"), r"backend: expected one of \('fmu', 'plain', 'auto'\), got 'bogus'"),
    (lambda s: s.with_overrides(plant="M=0.2"), "plant=: expected a dict of plant values, got a value of type str"),
    (lambda s: s.with_overrides(controllers=["fat"]), "controllers=: expected a dict"),
    (lambda s: s.with_overrides(controllers={"fat": 5}), r"controllers=\{'fat': ...\}: expected a dict"),
])
def test_the_api_refuses_a_wrong_type_as_a_user_error_before_any_work(call, said):
    with pytest.raises(UserError, match=said):
        call(pztsim.load_scenario(X5))


@pytest.mark.fmu
def test_a_path_error_is_one_short_line_and_the_users_mistake(project_fmus, tmp_path, capsys):
    """A path of 30 folders of 200 characters: exit 1 with a 6 kB line (the whole path, ENAMETOOLONG); a path that
    is there but is not a regular file was 'no such scenario file'."""
    long = tmp_path / "/".join(["a" * 200] * 30)
    err = _one_line_exit_2(capsys, ["run", str(X5), "--no-plots", "--no-progress", "--out", str(long), "--fmu-dir",
                                    str(project_fmus)], "--out")  # (the cache's FMUs would be built first, saying so)
    assert "characters)" in err
    _one_line_exit_2(capsys, ["run", f"{long}.toml"], "characters)")
    _one_line_exit_2(capsys, ["run", "/dev/zero"], "/dev/zero: expected a scenario file, got something that is not "
                                                   "a regular file")


@pytest.mark.fmu
def test_a_damaged_cached_fmu_is_rebuilt_not_refused(project_fmus, tmp_path):
    """A byte flipped in a cached FMU's compressed binary: it was not rebuilt (its sources' digest still matched)
    and the run was refused as 'its binary for this platform does not load (Bad CRC-32 ...)'."""
    import shutil

    from pztsim.fmu.build import ensure_built

    fmu = shutil.copy(project_fmus / "PIDController.fmu", tmp_path / "PIDController.fmu")
    with zipfile.ZipFile(fmu) as z:
        info = z.getinfo("binaries/linux64/PIDController.pythonfmu.so")
    data = bytearray(fmu.read_bytes())
    data[info.header_offset + 200] ^= 0xFF  # inside the compressed binary
    fmu.write_bytes(data)
    lines = []
    ensure_built(["PIDController"], tmp_path, log=lines.append)
    assert lines == [f"building PIDController.fmu into {tmp_path} (damaged)"]
    with zipfile.ZipFile(fmu) as z:
        assert z.testzip() is None


def test_an_fmus_log_is_bounded_and_a_huge_number_is_shown_short():
    """A user's FMU logging 10 kB a step kept every line (a 150 s run: 890 MB); a command of 1e300 V printed its
    total variation as 300 digits in the run's and the scorecard's tables."""
    from pztsim.fmi import LOG_LINE_BYTES, LOG_LINES_KEPT, FmuInstance
    from pztsim.units import fixed

    lines: list = []
    logger = FmuInstance._make_logger(lines)
    for k in range(5 * LOG_LINES_KEPT):
        logger(None, b"mine", 0, b"logAll", f"{k} ".encode() + b"x" * 10_000)
    assert LOG_LINES_KEPT <= len(lines) <= 2 * LOG_LINES_KEPT
    assert lines[-1].startswith(f"[ok] {5 * LOG_LINES_KEPT - 1} ") and max(map(len, lines)) < LOG_LINE_BYTES + 10
    assert fixed(1e300, 1) == "1e+300" and fixed(12.345, 1) == "12.3" and fixed(-2.5e12, 2) == "-2.5e+12"


def test_the_results_land_in_out_as_given_when_the_working_folder_changes(tmp_path, monkeypatch):
    """A user's FMU that changes the working folder during its steps sent a relative --out's results elsewhere
    (exit 0, the printed path the old one): --out is made absolute before the runs."""
    import os

    import pztsim.runner as runner

    real = runner.run_prepared

    def moving(prep, *args, **kwargs):
        os.chdir(tmp_path / "elsewhere")
        return real(prep, *args, **kwargs)

    (tmp_path / "here").mkdir()
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    monkeypatch.setattr(runner, "run_prepared", moving)
    short = pztsim.load_scenario(X5).with_overrides(trajectory={"waypoints": [0.0, 0.001]}).only("pid-karnopp")
    pztsim.run(short, backend="plain", out="results")
    assert (tmp_path / "here" / "results" / "x_cubic_5mms" / "summary.json").is_file()
    assert not (tmp_path / "elsewhere" / "results").exists()
