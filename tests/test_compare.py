"""`pztsim compare BEFORE AFTER`: results folders of `pztsim run` compared CSV by CSV, byte for byte, and
summary.json's metrics key by key without wall_s; exit 0 identical, 1 any difference, 2 a user mistake."""

import json
import shutil
from pathlib import Path

import pytest

import pztsim
from pztsim.cli import main
from pztsim.compare import compare
from pztsim.errors import UserError

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"


@pytest.fixture(scope="module")
def run_twice(tmp_path_factory):
    """The committed x_cubic_5mms run twice on the plain back end, written as `pztsim run` writes it."""
    tmp = tmp_path_factory.mktemp("compare")
    for name in ("a", "b"):
        pztsim.run(pztsim.load_scenario(SCENARIO).only("pid-karnopp", "fat"), backend="plain").write(tmp / name, plots=False)
    return tmp


@pytest.fixture
def before_after(run_twice, tmp_path):
    a, b = tmp_path / "before", tmp_path / "after"
    shutil.copytree(run_twice / "a", a)
    shutil.copytree(run_twice / "b", b)
    return a, b


def _edit_summary(folder, edit):
    path = folder / "x_cubic_5mms" / "summary.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc, indent=2) + "\n")


def test_two_runs_are_identical_but_for_wall_s(before_after, capsys):
    a, b = before_after
    _edit_summary(b, lambda d: d["runs"]["fat"].update(wall_s=d["runs"]["fat"]["wall_s"] + 1.0))
    _edit_summary(b, lambda d: d.update(file="/elsewhere/x_cubic_5mms.toml"))  # where the checkout was: no result
    c = compare(a, b)
    assert c.identical
    assert [(e.name, e.status) for e in c.csvs] == [("x_cubic_5mms/fat.csv", "same"),
                                                    ("x_cubic_5mms/pid-karnopp.csv", "same")]
    assert [(e.name, e.status) for e in c.summaries] == [("x_cubic_5mms/summary.json", "same")]
    assert main(["compare", str(a), str(b)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["same x_cubic_5mms/fat.csv", "same x_cubic_5mms/pid-karnopp.csv",
                   "same x_cubic_5mms/summary.json metrics",
                   "2 of 2 CSV files identical; the metrics of 1 of 1 summary.json identical (wall_s not compared)"]


def test_a_changed_csv_is_a_difference(before_after, capsys):
    a, b = before_after
    csv = b / "x_cubic_5mms" / "fat.csv"
    data = bytearray(csv.read_bytes())
    data[-2] = ord("9") if data[-2] != ord("9") else ord("8")  # the last digit of the last sample
    csv.write_bytes(bytes(data))
    assert [e.status for e in compare(a, b).csvs] == ["DIFF", "same"]
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "DIFF x_cubic_5mms/fat.csv\n" in out and "1 of 2 CSV files identical" in out


def test_a_csv_on_one_side_only_is_missing(before_after, capsys):
    a, b = before_after
    (b / "x_cubic_5mms" / "pid-karnopp.csv").unlink()
    shutil.copy(a / "x_cubic_5mms" / "fat.csv", b / "x_cubic_5mms" / "extra.csv")
    c = compare(a, b)
    assert [(e.name, e.status, e.missing_in) for e in c.csvs] == [
        ("x_cubic_5mms/extra.csv", "missing", "BEFORE"), ("x_cubic_5mms/fat.csv", "same", None),
        ("x_cubic_5mms/pid-karnopp.csv", "missing", "AFTER")]
    assert not c.identical
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "missing x_cubic_5mms/pid-karnopp.csv (not in AFTER)" in out
    assert "missing x_cubic_5mms/extra.csv (not in BEFORE)" in out


def test_a_changed_metric_is_named(before_after, capsys):
    a, b = before_after

    def edit(d):
        d["runs"]["fat"]["max_abs_error_m"] *= 1.0 + 1e-12
        d["runs"]["pid-karnopp"]["moves"][0]["rms_error_m"] = None
        del d["runs"]["pid-karnopp"]["control_tv_V_per_s"]

    _edit_summary(b, edit)
    (entry,) = compare(a, b).summaries
    assert entry.status == "DIFF"
    assert entry.keys == ("fat.max_abs_error_m", "pid-karnopp.control_tv_V_per_s", "pid-karnopp.moves[0].rms_error_m")
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert ("DIFF x_cubic_5mms/summary.json metrics: fat.max_abs_error_m, pid-karnopp.control_tv_V_per_s, "
            "pid-karnopp.moves[0].rms_error_m\n") in out
    assert "2 of 2 CSV files identical; the metrics of 0 of 1 summary.json identical" in out


def test_a_summary_on_one_side_only_is_missing(before_after):
    a, b = before_after
    (a / "x_cubic_5mms" / "summary.json").unlink()
    (entry,) = compare(a, b).summaries
    assert (entry.status, entry.missing_in) == ("missing", "BEFORE")


def test_user_mistakes_exit_2(before_after, tmp_path, capsys):
    a, _ = before_after
    empty = tmp_path / "empty"
    (empty / "x_cubic_5mms").mkdir(parents=True)
    with pytest.raises(UserError, match=r"AFTER .*nowhere: expected a results folder of pztsim run, no such folder"):
        compare(a, tmp_path / "nowhere")
    with pytest.raises(UserError, match=r"BEFORE .*empty: expected a results folder .* it has no \*/\*\.csv"):
        compare(empty, a)
    with pytest.raises(UserError, match=r"BEFORE .*fat\.csv: expected a results folder of pztsim run, got a file"):
        compare(a / "x_cubic_5mms" / "fat.csv", a)
    assert main(["compare", str(a), str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pztsim compare: error: AFTER ") and err.count("\n") == 1
