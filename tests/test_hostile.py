"""Hostile input refused (issue 29): each exits 2 with one short line naming the key and the bound, never
echoing the value, and writes nothing, in under 1 GB of memory and 60 s (a subprocess under those limits);
an FMU that does not load is a user error in every form it can be given; a loop that does not regulate is
flagged; and a property-based fuzz test mutates the committed scenario, suite and sweep files: a clean
refusal or a clean run, never another exception.  The bounds: docs/usage.md, "Bounds on the input files"."""

import os
import re
import resource
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pztsim
from conftest import ROOT
from pztsim.checks import MAX_DEPTH, MAX_LIST_ITEMS, MAX_STRING_CHARS, bracket_depth
from pztsim.cli import main
from pztsim.errors import FmuError, UserError
from pztsim.metrics import regulation
from pztsim.scenario import load_scenario
from pztsim.score.suite import load_suite
from pztsim.score.suite import MAX_CASES
from pztsim.sweep.spec import MAX_SAMPLES, load_spec

SCN = (ROOT / "scenarios" / "x_cubic_5mms.toml").read_text()
SUITE = (ROOT / "scenarios" / "suites" / "default.toml").read_text().replace('"../', f'"{ROOT}/scenarios/')
SWEEP = (ROOT / "scenarios" / "sweeps" / "x_cubic_5mms_plants.toml").read_text().replace('"../', f'"{ROOT}/scenarios/')
DEEP = 5000
ARRAY = "[" * DEEP + "]" * DEEP
INLINE = "{a = " * 4000 + "1" + "}" * 4000
MEMORY_LIMIT = 2 ** 30  # bytes of address space: the "under 1 GB of memory"
TIME_LIMIT_S = 60


def refused(capsys, argv, *words):
    """Run the CLI in-process; assert exit 2, one line on stderr under 2 kB naming ``words``; return it."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.encode()) < 2000 and err.count("\n") == 1, err[:500]
    for w in words:
        assert w in err, err
    return err


def hostile(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def waypoints(n):
    return SCN.replace("waypoints = [0.0, 0.005, 0.0]", "waypoints = [" + ", ".join(["0.001", "0.002"] * (n // 2)) + "]")


def delay(steps):
    return SCN.replace('coupling = "feedthrough"', f'coupling = "feedthrough"\ndelay_steps = {steps}')


CASES = {
    "scenario: arrays nested 5000 deep": ("run", SCN.replace("[run]", f"meta = {ARRAY}\n[run]"), [f"at most {MAX_DEPTH}"]),
    "scenario: inline tables nested 4000 deep": ("run", f"x = {INLINE}\n{SCN}", [f"at most {MAX_DEPTH}"]),
    "scenario: dotted keys 4500 deep": ("run", "a" + ".a" * 4500 + " = 1\n" + SCN, [f"at most {MAX_DEPTH}", "a.a.a"]),
    "scenario: delay_steps 3e8": ("run", delay(300_000_000), ["[run] delay_steps", "at most 1 s", "400 steps"]),
    "scenario: delay_steps 2**63 - 1": ("run", delay(2 ** 63 - 1), ["[run] delay_steps", "at most 1 s"]),
    "scenario: 150k waypoints": ("run", waypoints(150_000), ["waypoints", f"at most {MAX_LIST_ITEMS} items", "150000"]),
    "scenario: 1M waypoints": ("run", waypoints(1_000_000), ["waypoints", f"at most {MAX_LIST_ITEMS} items"]),
    "scenario: 5 MB description": ("run", SCN.replace('description = """', 'description = """' + "x" * 5_000_000),
                                   ["description", f"at most {MAX_STRING_CHARS} characters"]),
    "suite: arrays nested 5000 deep": ("score", f"z = {ARRAY}\n{SUITE}", [f"at most {MAX_DEPTH}"]),
    "suite: inline tables nested 4000 deep": ("score", f"z = {INLINE}\n{SUITE}", [f"at most {MAX_DEPTH}"]),
    "suite: case ../up": ("score", SUITE.replace('name = "x_cubic_2mms"', 'name = "../up"'), ["[[case]] #1 name", "'/'"]),
    "suite: name ../up": ("score", SUITE.replace('name = "default"', 'name = "../up"'), ["name: expected a folder-safe"]),
    "suite: 5000 cases": ("score", SUITE + "\n".join(f'[[case]]\nname = "c{i}"\nkind = "nominal"\n'
                                                      f'scenario = "{ROOT}/scenarios/x_cubic_5mms.toml"'
                                                      for i in range(5000)),
                          ["[[case]]", f"at most {MAX_CASES} [[case]] tables"]),
    "suite: 5 MB description": ("score", SUITE.replace('description = "', 'description = "' + "x" * 5_000_000),
                                ["description", f"at most {MAX_STRING_CHARS} characters"]),
    "sweep: arrays nested 5000 deep": ("sweep", f"z = {ARRAY}\n{SWEEP}", [f"at most {MAX_DEPTH}"]),
    "sweep: inline tables nested 4000 deep": ("sweep", f"z = {INLINE}\n{SWEEP}", [f"at most {MAX_DEPTH}"]),
    "sweep: name ../up": ("sweep", SWEEP.replace('name = "x_cubic_5mms_plants"', 'name = "../up"'),
                          ["name: expected a folder-safe"]),
    "sweep: 1e12 samples": ("sweep", SWEEP.replace("samples = 200", "samples = 1000000000000"),
                            ["samples", f"at most {MAX_SAMPLES}"]),
    "sweep: 5 MB description": ("sweep", SWEEP.replace('description = "', 'description = "' + "x" * 5_000_000),
                                ["description", f"at most {MAX_STRING_CHARS} characters"]),
    # found by a longer fuzz (2026-12-25): tracebacks, a silent 0-step run, a value the project's laws do not have
    "scenario: speed 1e308": ("run", SCN.replace("speed = 0.005 ", "speed = 1e308 "),
                              ["[trajectory] speed: the move 0.0 -> 0.005 m", "not a finite double"]),
    "scenario: speed 1e-200": ("run", SCN.replace("speed = 0.005 ", "speed = 1e-200 "), ["[trajectory] speed"]),
    "scenario: dwell 1e308": ("run", SCN.replace("dwell = 0.5 ", "dwell = 1e308 "),
                              ["[run] stop: expected a reference that ends within 3600 s"]),
    "scenario: step 1e-320": ("run", SCN.replace("step = 0.0025", "step = 1e-320", 1),
                              ["[run] step: expected a communication step of 1e-05 to 0.05 s"]),
    "scenario: stop 1e-300": ("run", SCN.replace("[run]\n", "[run]\nstop = 1e-300\n"),
                              ["[run] stop: expected a whole number (at least 1) of steps"]),
    "scenario: name of 300 characters": ("run", SCN.replace('name = "x_cubic_5mms"', 'name = "' + "n" * 300 + '"'),
                                         ["name: expected a folder-safe name: 1 to 120"]),
    "scenario: Kp = true": ("run", SCN.replace("friction_model = 2\n", "friction_model = 2\nKp = true\n", 1),
                            ["[[controller]] pid-karnopp parameters.Kp", "PIDController has no Boolean parameter"]),
    "suite: a case's trajectory = 5": ("score", SUITE.replace('name = "x_cubic_2mms"\n',
                                                              'name = "x_cubic_2mms"\ntrajectory = 5\n', 1),
                                       ["[[case]] x_cubic_2mms trajectory: expected a table"]),
}


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CPU, (TIME_LIMIT_S, TIME_LIMIT_S))


@pytest.mark.parametrize("case", list(CASES))
def test_hostile_input_exits_2_with_one_line_and_writes_nothing(case, tmp_path):
    """In a subprocess limited to 1 GB of address space and 60 s of CPU: a refusal that allocated the value
    first (issue 29: delay_steps = 3e8 grew to 6.5 GB) dies of MemoryError there, with exit 1 and a traceback."""
    command, text, words = CASES[case]
    path = hostile(tmp_path, "hostile.toml", text)
    out = tmp_path / "out"
    before = sorted(tmp_path.rglob("*"))
    proc = subprocess.run([sys.executable, "-m", "pztsim.cli", command, str(path), "--out", str(out), "--no-progress",
                           "--fmu-dir", str(tmp_path / "fmus")], capture_output=True, text=True,
                          timeout=TIME_LIMIT_S, preexec_fn=_limits, cwd=tmp_path)
    err = proc.stderr
    assert proc.returncode == 2, err[-1000:]
    assert len(err.encode()) < 2000 and err.count("\n") == 1 and "Traceback" not in err, err[:500]
    for w in words:
        assert w in err, err
    assert "0.001, 0.002" not in err and "xxxxxxxx" not in err  # the value is never echoed
    assert sorted(tmp_path.rglob("*")) == before  # nothing written, --out and --fmu-dir not even made


@pytest.mark.parametrize("value, words", [("[" * DEEP + "]" * DEEP, [f"nested at most {MAX_DEPTH} deep"]),
                                          ("[" + ", ".join(["0.001"] * 15000) + "]", [f"at most {MAX_LIST_ITEMS} items"]),
                                          ("'" + "x" * 100_000 + "'", [f"at most {MAX_STRING_CHARS} characters"]),
                                          ("300000000", ["delay_steps", "at most 1 s"])])
def test_a_hostile_set_value_is_refused_like_a_file(value, words, tmp_path, capsys):
    """``--set run.delay_steps=...``: the value is parsed as TOML (its parser recursed into a RecursionError)."""
    out = tmp_path / "out"
    err = refused(capsys, ["run", str(ROOT / "scenarios" / "x_cubic_5mms.toml"), "--set", f"run.delay_steps={value}",
                           "--out", str(out), "--no-progress"], "delay_steps", *words)
    assert "0.001, 0.001" not in err and "xxxxxxxx" not in err
    assert not out.exists()


@pytest.mark.parametrize("argv, words", [
    (["score", "s.toml", "--workers", "999999999999"], ["--workers: expected a whole number in 1 .. 256"]),
    (["run", "s.toml", "--figure-workers", "99999999999999999999"], ["--figure-workers", "in 0 .. 64"]),
    (["tune", "s.toml", "--label", "a", "--param", "Kp=1:2", "--seed", "-1"], ["--seed", "in 0 .. 4294967295"]),
    (["tune", "s.toml", "--label", "a", "--param", "Kp=1:2", "--popsize", "99999999999999999999"], ["--popsize"]),
    (["run-ssp", "a.ssp", "--observe", "a.b", "--steps", "0", "--out", "x.csv"], ["--steps", "in 1 .. 10000000"]),
    (["run-ssp", "a.ssp", "--observe", "a.b", "--steps", "99999999999999999999", "--out", "x.csv"], ["--steps"]),
    (["run"], ["the following arguments are required: scenario"]),
    (["run", "s.toml", "--out", ""], ["--out: expected a file or folder path, got ''"]),  # not the working folder
    (["sweep", "s.toml", "--fmu-dir", " "], ["--fmu-dir: expected a file or folder path"]),
    (["export-ssp", "s.toml", "--out", ""], ["--out: expected a file or folder path"]),
])
def test_a_command_line_count_beyond_its_bound_is_refused_in_one_line(argv, words, capsys):
    """Found by a longer fuzz: --workers 1e23 built a LocalCluster spec of that many workers (1.35 GB in 5 s),
    --figure-workers and --seed gave tracebacks, run-ssp --steps 0 an IndexError and 1e20 a run without end; and
    every usage error was a 5-line usage block."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith(f"pztsim {argv[0]}: error: "), err
    for w in words:
        assert w in err, err


def test_unreadable_json_and_marked_files_are_user_errors(tmp_path, capsys):
    """report and compare read summary.json files, --update a marked Markdown file: each way they can be unreadable
    was a traceback (JSONDecodeError, UnicodeDecodeError, RecursionError, AttributeError, KeyError, ValueError)."""
    results = tmp_path / "results"
    bad = {"json": "{bad json", "deep": "[" * 200_000 + "]" * 200_000, "list": "[1, 2]",
           "runs": '{"scenario": "x", "runs": [1, 2]}', "no-scenario": '{"runs": {"a": {"axes": {}}}}'}
    for name, text in bad.items():
        folder = results / name
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(text)
        refused(capsys, ["report", "--results", str(results)], "summary.json")
        (folder / "summary.json").unlink()
        folder.rmdir()
    (results / "bin").mkdir()
    (results / "bin" / "summary.json").write_bytes(b"\xff\xfe\x00junk")
    refused(capsys, ["report", "--results", str(results)], "summary.json", "cannot read it")
    deep = tmp_path / "deep" / "scn"
    deep.mkdir(parents=True)
    (deep / "fat.csv").write_text("time,x\n0,0\n")
    (deep / "summary.json").write_text("[" * 200_000 + "]" * 200_000)
    refused(capsys, ["compare", str(deep.parent), str(deep.parent)], "summary.json", "nested too deep")
    reversed_ = tmp_path / "reversed.md"
    reversed_.write_text("<!-- results:end -->\nfoo\n<!-- results:begin -->\n")
    refused(capsys, ["report", "--results", str(results), "--update", str(reversed_)],
            "expected the markers <!-- results:begin --> and then <!-- results:end -->")
    binary = tmp_path / "binary.md"
    binary.write_bytes(b"\xff\xfe\x00")
    refused(capsys, ["report", "--results", str(results), "--update", str(binary)], "cannot read it")
    refused(capsys, ["report", "--results", str(results), "--update", str(tmp_path / "missing.md")], "cannot read it")
    # a FIFO hung, /dev/zero (or a link to it) grew to 24 GB: only a regular file of at most 16 MB is read
    fifo = tmp_path / "fifo.md"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.md"
    zero.symlink_to("/dev/zero")
    big = tmp_path / "big.md"
    with open(big, "wb") as f:
        f.truncate(17 * 2 ** 20)
    for odd, said in ((fifo, "got something that is not a regular file"), (zero, "not a regular file"),
                      (big, "of at most 16 MB, got 17.0 MB")):
        refused(capsys, ["report", "--results", str(results), "--update", str(odd)], said)
    shutil.rmtree(results / "bin")
    (results / "odd").mkdir()
    os.mkfifo(results / "odd" / "summary.json")
    refused(capsys, ["report", "--results", str(results)], "summary.json", "not a regular file")


def test_an_edited_summary_is_refused_by_key_and_a_staging_folder_is_not_a_result(tmp_path, capsys):
    """report read whatever a summary.json held: a missing or null metric, a string in place of a number, a table
    of axes that is not one were tracebacks (KeyError, TypeError); NaN and -inf were printed in the table, and a
    summary whose scenario is not its folder's got that scenario's claims of the paper.  A run killed while
    writing leaves a hidden staging folder (.<name>.tmp.<pid>.<hex>): report and compare listed it as a result."""
    import json

    short = load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").with_overrides(
        trajectory={"waypoints": [0.0, 0.001]}).only("pid-karnopp")
    results = tmp_path / "results"
    pztsim.run(short, backend="plain", out=results)
    summary = results / "x_cubic_5mms" / "summary.json"
    good = json.loads(summary.read_text())
    for edit, said in [
        (lambda m: m.pop("first_move_max_error_m"), "runs.pid-karnopp.first_move_max_error_m: expected a finite "
                                                     "number >= 0 or null (a summary written by `pztsim run`), got "
                                                     "nothing"),
        (lambda m: m.update(max_abs_error_m=-1.0), "max_abs_error_m: expected a finite number >= 0 or null (a "
                                                   "summary written by `pztsim run`), got -1.0"),
        (lambda m: m.update(max_abs_error_m="3e-6"), "runs.pid-karnopp.max_abs_error_m: expected a finite number"),
        (lambda m: m.update(max_abs_error_m=float("nan")), "got nan"),
        (lambda m: m.update(reversal_peak_m=float("-inf")), "got -inf"),
        (lambda m: m.update(control_tv_V_per_s=None), "control_tv_V_per_s: expected a finite number >= 0 (a summary"),
    ]:
        doc = json.loads(json.dumps(good))
        edit(doc["runs"]["pid-karnopp"])
        summary.write_text(json.dumps(doc))
        refused(capsys, ["report", "--results", str(results)], str(summary), said)
    injected = "a\n<!-- results:end -->\n"  # a second end marker written into the README, for good
    summary.write_text(json.dumps({**good, "runs": {injected: good["runs"]["pid-karnopp"]}}))
    refused(capsys, ["report", "--results", str(results)], str(summary), "runs: expected labels of 1 to 120 letters, "
                                                                          "digits, '_', '-' or '.'")
    summary.write_text(json.dumps({**good, "scenario": "x_sine_1mm_0p5hz"}))
    refused(capsys, ["report", "--results", str(results)], "the summary of scenario 'x_sine_1mm_0p5hz' in the folder "
                                                           "'x_cubic_5mms'")
    summary.write_text(json.dumps(good))
    staging = results / ".x_sine_1mm_0p5hz.tmp.12345.0123abcd"
    staging.mkdir()
    (staging / "summary.json").write_text(json.dumps({**good, "scenario": "x_sine_1mm_0p5hz"}))
    (staging / "pid-karnopp.csv").write_text("time\n0\n")
    assert main(["report", "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "| x_cubic_5mms | pid-karnopp |" in out and "x_sine" not in out
    assert main(["compare", str(results), str(results)]) == 0
    assert ".x_sine" not in capsys.readouterr().out


def test_a_two_axis_file_is_not_identified_as_one_axis(tmp_path, capsys):
    """identify read only [plant] and identified the default x preset of an X-Y file (exit 0)."""
    refused(capsys, ["identify", str(ROOT / "scenarios" / "xy_circle_1mm_0p5hz.toml"), "--out", str(tmp_path / "o"),
                     "--no-progress"], "expected a one-axis scenario with a [plant] to identify")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text, words", [("def f(:\n", ["not a Python script (line 1)"]),
                                         ("x = 1\n", ["a class deriving from Fmi2Slave"]),
                                         ("x = '\0'\n\0", ["not a Python script"])])
def test_a_script_that_is_not_a_slave_is_refused_before_pythonfmu(text, words, tmp_path, capsys):
    """pztsim build of a user script: pythonfmu's own 14-29-line traceback, exit 1."""
    script = tmp_path / "Mine.py"
    script.write_text(text)
    refused(capsys, ["build", str(script), "--out", str(tmp_path / "fmus")], "Mine.py", *words)
    assert not list((tmp_path / "fmus").glob("*.fmu"))


MANY_KEYS = ["plant." + k for k in ("Kf", "Kfv", "u_max", "v_max", "sigma0", "sigma1", "Fc_pos", "Fs_pos", "vs_pos",
                                    "sigma2_pos", "Fc_neg", "Fs_neg", "vs_neg", "sigma2_neg", "offset_ripple_period")] + [
    f"controller.{lab}.{k}" for lab, keys in (("pid-karnopp", ("Kp", "KD", "f_vd")), ("pid-tuned", ("Kp", "KD", "KI")),
                                               ("fat", ("k0", "k1", "Q11", "f_vd"))) for k in keys]


def test_a_sweep_refusal_names_the_blamed_keys_only(tmp_path, capsys):
    """A draw that breaks the scenario was reported with the values of every varied key: 2.1 kB at 39 keys, and
    without bound with more.  Only the blamed keys (at most 8) and their values are shown."""
    vary = '[[vary]]\nkey = "plant.M"\nuniform = [100.0, 200.0]\nrelative = true\n' + "".join(
        f'[[vary]]\nkey = "{k}"\nuniform = [0.999, 1.001]\nrelative = true\n' for k in MANY_KEYS)
    spec = hostile(tmp_path, "many.toml", f'name = "many"\nscenario = "{ROOT}/scenarios/x_cubic_5mms.toml"\n'
                                          f"samples = 3\nseed = 1\n{vary}")
    err = refused(capsys, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--no-progress"],
                  "[[vary]] #1 key plant.M: expected draws that make a valid scenario, got {'plant.M': ",
                  "expected a moving mass")
    assert "plant.Kf" not in err and len(err.encode()) < 600, err
    assert not (tmp_path / "o").exists()


def test_control_characters_of_a_name_are_escaped_not_printed(capsys):
    """A scenario name from the command line with an ESC sequence, a newline and a right-to-left override:
    one line, the characters escaped (they would recolour the terminal or forge a second line)."""
    err = refused(capsys, ["run", "x\x1b[31my\nz\u202e", "--no-plots"], "no such scenario file",
                  "x\\x1b[31my\\nz\\u202e")
    assert "\x1b" not in err and "\u202e" not in err


def test_a_long_value_is_described_not_echoed(tmp_path):
    path = hostile(tmp_path, "s.toml", SCN.replace("speed = 0.005", "speed = '" + "5" * 3000 + "'"))
    with pytest.raises(UserError) as exc:
        load_scenario(path)
    assert "speed" in str(exc.value) and "a string of 3000 characters" in str(exc.value) and "5555" not in str(exc.value)


def test_a_leading_byte_order_mark_is_read_as_none(tmp_path):
    """Windows editors write UTF-8 with a BOM; tomllib reads it as an invalid statement at line 1 (the longer fuzz's
    finding): the file loads as the same file without it (and a BOM later in the file is still TOML's error)."""
    path = tmp_path / "s.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SCN.encode())
    assert load_scenario(path).raw == load_scenario(hostile(tmp_path, "plain.toml", SCN)).raw
    path.write_bytes(SCN.encode() + b"\xef\xbb\xbf")
    with pytest.raises(UserError, match="not valid TOML"):
        load_scenario(path)


def test_the_bracket_scan_skips_strings_and_comments():
    text = 'a = "[[[[\\"[[" # [[[[\nb = \'\'\'[[[[\'\'\'\nc = """[[\\"""[[["""\nd = [[1], {e = [2]}]\n[f]\n'
    assert bracket_depth(text) == (3, 4)


def junk_fmu(src: Path, dst: Path, which: str) -> Path:
    """``src`` with junk for its linux64 binary: ``which`` = "shim" (the .so hosts load: dlopen fails) or
    "pythonfmu" (the binary the shim loads: fmi2Instantiate returns NULL)."""
    ends = {"shim": lambda n: n.endswith(".so") and not n.endswith(".pythonfmu.so"),
            "pythonfmu": lambda n: n.endswith(".pythonfmu.so")}[which]
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w") as b:
        for n in a.namelist():
            data = a.read(n)
            if n.startswith("binaries/linux64/") and ends(n):
                data = b"\x7fELF" + bytes(range(256)) * 4
            b.writestr(n, data)
    return dst


def junk_archive(good: Path, junk: Path, dst: Path) -> Path:
    """The archive ``good`` with its resources/PIDController.fmu replaced by ``junk``."""
    with zipfile.ZipFile(good) as a, zipfile.ZipFile(dst, "w") as b:
        for n in a.namelist():
            b.writestr(n, junk.read_bytes() if n == "resources/PIDController.fmu" else a.read(n))
    return dst


FORMS = ["run", "score --controller", "sweep", "export-ssp", "run-ssp --with libcosim", "run-ssp --with fmpy",
         "run-ssp --with ecospy"]


@pytest.mark.fmu
@pytest.mark.parametrize("which", ["shim", "pythonfmu"])
@pytest.mark.parametrize("form", FORMS)
def test_an_fmu_whose_binary_does_not_load_is_a_user_error_in_every_form(form, which, project_fmus, tmp_path,
                                                                          capsys):
    """Before: a traceback (run with a junk pythonfmu binary, fmpy.ssp, fmu-tables), a segfault (ecospy), a
    scorecard of failed rows with exit 0 (score), a sweep of failed samples, or an archive written."""
    fmu = junk_fmu(project_fmus / "PIDController.fmu", tmp_path / "Junk.fmu", which)
    scn = hostile(tmp_path, "junk.toml", SCN.split("[[controller]]")[0] + f'[[controller]]\nlabel = "junk"\nfmu = "{fmu}"\n')
    out, fmus = tmp_path / "out", ["--fmu-dir", str(project_fmus)]
    archive = None
    if form.startswith("run-ssp"):
        good = tmp_path / "good.ssp"
        assert main(["export-ssp", str(ROOT / "scenarios" / "x_cubic_5mms.toml"), "--label", "pid-karnopp",
                     "--out", str(good), *fmus]) == 0
        archive = junk_archive(good, fmu, tmp_path / "junk.ssp")
        capsys.readouterr()
    argv = {"run": ["run", str(scn), "--out", str(out), *fmus, "--no-progress", "--no-plots"],
            "score --controller": ["score", "--controller", f"junk={fmu}", "--out", str(out), *fmus, "--no-progress",
                                   "--no-plots"],
            "sweep": ["sweep", str(hostile(tmp_path, "sweep.toml", SWEEP.replace(str(ROOT / "scenarios" / "x_cubic_5mms.toml"),
                                                                               str(scn)))),
                      "--out", str(out), *fmus, "--no-progress", "--no-plots", "--workers", "1"],
            "export-ssp": ["export-ssp", str(scn), "--label", "junk", "--out", str(tmp_path / "out.ssp"), *fmus],
            }.get(form)
    if argv is None:  # run-ssp --with TOOL: every FMU of the archive is checked before the host sees it
        argv = ["run-ssp", str(archive), "--with", form.split()[-1], "--observe", "plant.x", "--out", str(out)]
    refused(capsys, argv, "junk.ssp" if archive else "Junk.fmu", "does not load")
    assert not out.exists() and not (tmp_path / "out.ssp").exists()


@pytest.mark.fmu
@pytest.mark.parametrize("form", ["run", "sweep", "score --workers 2"])
def test_a_project_fmu_that_does_not_load_in_fmu_dir_is_a_user_error(form, project_fmus, tmp_path, capsys):
    """A PZTStage.fmu in --fmu-dir whose source record is current but whose binary is junk: refused before
    anything runs (a sweep ran 200 samples that each failed, exit 1, and wrote them)."""
    fmus = tmp_path / "fmus"
    shutil.copytree(project_fmus, fmus)
    junk_fmu(project_fmus / "PZTStage.fmu", fmus / "PZTStage.fmu", "pythonfmu")
    out = tmp_path / "out"
    argv = {"run": ["run", str(ROOT / "scenarios" / "x_cubic_5mms.toml"), "--only", "fat"],
            "sweep": ["sweep", str(ROOT / "scenarios" / "sweeps" / "x_cubic_5mms_plants.toml"), "--workers", "1"],
            "score --workers 2": ["score", "--workers", "2"]}[form]
    refused(capsys, [*argv, "--out", str(out), "--fmu-dir", str(fmus), "--no-progress", "--no-plots"],
            "PZTStage.fmu", "does not load")
    assert not out.exists()


@pytest.mark.fmu
@pytest.mark.parametrize("content", ["not a zip", "no modelDescription.xml"])
@pytest.mark.parametrize("form", ["run", "score --controller", "fmu-tables"])
def test_a_file_that_is_not_an_fmu_is_a_user_error(form, content, project_fmus, tmp_path, capsys):
    fmu = tmp_path / "Junk.fmu"
    if content == "not a zip":
        fmu.write_bytes(b"\x7fELF" + bytes(range(256)))
    else:
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("binaries/linux64/Junk.so", b"\x7fELF")
    scn = hostile(tmp_path, "junk.toml", SCN.split("[[controller]]")[0] + f'[[controller]]\nlabel = "junk"\nfmu = "{fmu}"\n')
    out, fmus = tmp_path / "out", ["--fmu-dir", str(project_fmus)]
    argv = {"run": ["run", str(scn), "--out", str(out), *fmus, "--no-progress", "--no-plots"],
            "score --controller": ["score", "--controller", f"junk={fmu}", "--out", str(out), *fmus, "--no-progress"],
            "fmu-tables": ["fmu-tables", str(fmu), "--out", str(out)]}[form]
    refused(capsys, argv, "Junk.fmu", {"not a zip": "not a readable zip archive",
                                       "no modelDescription.xml": "cannot read modelDescription.xml"}[content])
    assert not out.exists()


@pytest.mark.fmu
@pytest.mark.parametrize("form", ["run", "score --controller"])
def test_an_fmu_whose_inputs_share_a_value_reference_is_a_user_error(form, project_fmus, tmp_path, capsys):
    """Every valueReference made 0: setting x_ref set x_meas too, and the loop ran (flagged NOT REGULATING)."""
    fmu = tmp_path / "Alias.fmu"
    with zipfile.ZipFile(project_fmus / "PIDController.fmu") as src, zipfile.ZipFile(fmu, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'valueReference="\d+"', b'valueReference="0"', data)
            dst.writestr(info, data)
    scn = hostile(tmp_path, "alias.toml", SCN.split("[[controller]]")[0] + f'[[controller]]\nlabel = "alias"\nfmu = "{fmu}"\n')
    out, fmus = tmp_path / "out", ["--fmu-dir", str(project_fmus)]
    argv = {"run": ["run", str(scn), "--out", str(out), *fmus, "--no-progress", "--no-plots"],
            "score --controller": ["score", "--controller", f"alias={fmu}", "--out", str(out), *fmus,
                                   "--no-progress"]}[form]
    refused(capsys, argv, "Alias.fmu", "share the Real value reference 0; expected each input its own")
    assert not out.exists()


def test_a_loop_that_does_not_regulate_is_flagged(tmp_path):
    """Kp = 0: the PID has no position feedback; it ran to 717 um without a word.  (With the longest
    description allowed, which summary.json copies: the file stays small.)"""
    longest = SCN.replace('description = """', 'description = """' + "x" * (MAX_STRING_CHARS - 200))
    text = longest.split("[[controller]]")[0] + ('[[controller]]\nlabel = "pid0"\nfmu = "PIDController"\n'
                                             '[controller.parameters]\nKp = 0.0\n'
                                             '[[controller]]\nlabel = "fat"\nfmu = "FATController"\n')
    res = pztsim.run(hostile(tmp_path, "kp0.toml", text), backend="plain")
    bad, good = res.runs["pid0"].metrics, res.runs["fat"].metrics
    assert bad["steady_state_error_m"] > 10e-6 and bad["regulates"] is False
    assert good["regulates"] is True and good["saturated_s"] < 1.0
    table = res.table()
    assert re.search(r"pid0 .* NO$", table, re.M) and re.search(r"fat .* yes$", table, re.M)
    assert "NOT REGULATING: pid0 (x)" in table and "NOT REGULATING: fat" not in table
    assert res.summary()["runs"]["pid0"]["regulates"] is False
    folder = res.write(tmp_path / "out", plots=False)
    assert (folder / "summary.json").stat().st_size < 100_000


def test_a_command_at_its_limit_for_over_a_second_does_not_regulate():
    t = np.arange(1200) * 0.0025
    u = np.where((t >= 0.5) & (t < 1.7), -10.0, 1.0)  # 1.2 s at -u_max
    m = regulation(t, 1e-6, u, 10.0)
    assert m["saturated_s"] == pytest.approx(1.2, abs=0.0025) and m["regulates"] is False
    m = regulation(t, 1e-6, np.where(t < 0.9, 10.0, 0.0), 10.0)  # 0.9 s
    assert m["saturated_s"] == pytest.approx(0.9, abs=0.0025) and m["regulates"] is True
    assert regulation(t, 11e-6, np.zeros_like(t), 10.0) == {"saturated_s": 0.0, "regulates": False}


# --- the fuzz test -----------------------------------------------------------------------------------------

NUMBER = re.compile(r"(?<![\w.\"])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.\"])")
VALUES = st.sampled_from(["0", "-1", "1e308", "-1e308", "nan", "inf", "-inf", "1e-320", "300000000", "1.5",
                          "99999999999999999999", '""', '"../up"', "[]", "{}", "true", "[1, 2]", '"x"'])


# whole values of other types (a table where a number goes, a date, a string); a longer fuzz with these found the
# tracebacks of docs/changelog.md, "hostile input found by a longer fuzz"
RHS = st.sampled_from(["0", "-1", "1e308", "nan", "inf", "-0.0", "1e-320", "300000000", "1.5", "5",
    '""', '"x"', '"../up"', '"PIDController"', '"FATController"', '"x_cubic_5mms"', "[]", "{}", "true", "false",
    "[1, 2]", "[0.001, 0.001]", "[[1, 2], [3, 4]]", "[{}]", "[{a = 1}]", "{a = 1}", "{x = 1}", "{plant = {M = 1}}",
    "{plant = 5}", "[\"a\"]", "1979-05-27", "1979-05-27T07:32:00Z", "07:32:00", "9223372036854775807",
    "-9223372036854775808", "[1, \"a\"]", "{waypoints = 5}", "{M = 0.2}", "{Fc_pos = 1.1}", "[0, 0]", "[[]]"])


@st.composite
def mutated(draw, text):
    """The committed file with one to three mutations: a number replaced, a line dropped or duplicated,
    brackets wrapped around a value, text inserted, a whole value replaced by one of another type, a table
    header preceded by a key of its name, or a key given twice."""
    for _ in range(draw(st.integers(1, 3))):
        lines = text.splitlines()
        kind = draw(st.sampled_from(["number", "drop", "dup", "wrap", "insert", "value", "value", "table", "key"]))
        if kind == "number":
            spots = list(NUMBER.finditer(text))
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                text = text[:m.start()] + draw(VALUES) + text[m.end():]
        elif kind in ("drop", "dup") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i:i + 1] = [] if kind == "drop" else [lines[i], lines[i]]
            text = "\n".join(lines) + "\n"
        elif kind == "wrap":
            spots = [m for m in re.finditer(r"= (.+)$", text, re.M)]
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                n = draw(st.sampled_from([1, 2, MAX_DEPTH + 1, 3000]))
                text = text[:m.start(1)] + "[" * n + m.group(1) + "]" * n + text[m.end(1):]
        elif kind == "value":
            spots = [m for m in re.finditer(r"= (.+)$", text, re.M)]
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                text = text[:m.start(1)] + draw(RHS) + text[m.end(1):]
        elif kind == "table":
            spots = [m for m in re.finditer(r"^\[+([^\]]+)\]+$", text, re.M)]
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                name = m.group(1).split(".")[-1]
                text = text[:m.start()] + name + " = " + draw(RHS) + "\n" + text[m.start():]
        elif kind == "key":
            spots = [m for m in re.finditer(r"^([A-Za-z_][\w.]*) = ", text, re.M)]
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                text = text[:m.start()] + m.group(1) + " = " + draw(RHS) + "\n" + text[m.start():]
        else:
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.text(st.characters(codec="utf-8"), max_size=20)) + text[at:]
    return text


# derandomize: the same examples on every machine (CI does not turn red on a new draw); a finding is a new
# committed case above
FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
MAX_RUNS = 8  # runs of the scenarios that load (plain back end, ~0.1 s per controller): a few, not a study


def clean(load, path, runs=None):
    """``load(path)``: a UserError of one short line (the CLI's exit 2), or a loaded file; a loaded scenario
    is run (the first MAX_RUNS): it gives metrics or fails as a simulation (FmuError, the CLI's exit 1)."""
    try:
        loaded = load(path)
    except UserError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) < 2000, message[:300]
        return None
    if runs is not None and len(runs) < MAX_RUNS and loaded.stop <= 5.0:
        try:
            res = pztsim.run(loaded, backend="plain")
        except (UserError, FmuError) as exc:
            runs.append(type(exc).__name__)
        else:
            assert all(r.metrics["steps"] == loaded.n_steps for r in res.runs.values())
            runs.append(res)
    return loaded


RUNS = []


@FUZZ
@given(text=mutated(SCN))
def test_fuzz_scenario_files(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "x.toml"
    path.write_text(text, encoding="utf-8")
    clean(load_scenario, path, RUNS)


@settings(FUZZ, max_examples=25)
@given(text=mutated(SUITE))
def test_fuzz_suite_files(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "suite.toml"
    path.write_text(text, encoding="utf-8")
    clean(load_suite, path)


@settings(FUZZ, max_examples=40)
@given(text=mutated(SWEEP))
def test_fuzz_sweep_files(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "sweep.toml"
    path.write_text(text, encoding="utf-8")
    clean(load_spec, path)


def test_contradictory_or_repeated_options_are_refused_not_ignored(pgain_fmu, tmp_path, capsys):
    """Found by a hunt: each was silently ignored or overridden before."""
    two = [f"me={pgain_fmu}", f"me={pgain_fmu}"]
    refused(capsys, ["score", "--controller", two[0], "--controller", two[1], "--out", str(tmp_path / "o")],
            "--controller 'me': given twice")
    refused(capsys, ["score", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2", "--out", str(tmp_path / "o")],
            "--workers: starts local workers; with --scheduler")
    refused(capsys, ["bench", "--sweep", "--figures"], "--sweep and --figures: expected one of them")
    with pytest.raises(SystemExit) as usage:  # a positional path too (it wrote the tree into the working folder)
        main(["export-cross-check", ""])
    assert usage.value.code == 2 and "argument DIR: expected a file or folder path, got ''" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_report_update_of_a_linked_readme_writes_through_the_link(tmp_path, capsys):
    """`report --update LINK.md` replaced the link by a regular file; the README it pointed at stayed old."""
    short = load_scenario(ROOT / "scenarios" / "x_cubic_5mms.toml").with_overrides(
        trajectory={"waypoints": [0.0, 0.001]}).only("pid-karnopp")
    results = tmp_path / "results"
    pztsim.run(short, backend="plain", out=results)
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- results:begin -->\nold\n<!-- results:end -->\nb\n")
    link = tmp_path / "LINK.md"
    link.symlink_to(readme)
    assert main(["report", "--results", str(results), "--update", str(link)]) == 0
    assert link.is_symlink() and "| x_cubic_5mms | pid-karnopp |" in readme.read_text()
