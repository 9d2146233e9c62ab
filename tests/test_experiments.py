"""experiments/: each experiment runs as ``python -m experiments.<name>`` from the repository root and, at tiny
sizes, prints its headings (its numbers belong to the docs that quote them).  contour_generality's run is
checked in tests/test_xy.py."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = sorted(p.stem for p in (ROOT / "experiments").glob("*.py") if not p.stem.startswith("_"))


def test_every_experiment_is_listed():
    assert EXPERIMENTS == ["contour_generality", "fat_nominal", "fat_targets", "loop_damping", "move_table_bound",
                           "stuck_step_plants", "sweep_reading"]


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_runs_as_a_module_from_the_repository_root(name):
    """``python -m experiments.<name> --help``: the module's own parser, described by the first line of its
    docstring, which also says where the docs quote it."""
    doc = ast.get_docstring(ast.parse((ROOT / "experiments" / f"{name}.py").read_text()))
    assert "Quoted in" in doc and ("docs/" in doc or "README" in doc)
    proc = subprocess.run([sys.executable, "-m", f"experiments.{name}", "--help"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ") and " ".join(doc.splitlines()[0].split()[:4]) in " ".join(
        proc.stdout.split()), proc.stdout


def test_fat_targets_prints_its_table(capsys):
    from experiments import fat_targets

    assert fat_targets.main(["--only", "x_cubic_2mms"]) == 0
    out = capsys.readouterr().out
    assert "| case | PID-Karnopp um | FAT paper um | FAT new um |" in out and "| x_cubic_2mms |" in out
    # issue #10's targets (against Table 1's FAT), superseded by issue #22's scorecard: the count is reported, not claimed
    assert re.search(r"^[01] of 1 cases meet their target \(new FAT\)", out, re.M)


def test_loop_damping_prints_its_table(capsys):
    from experiments import loop_damping

    assert loop_damping.main([]) == 0
    out = capsys.readouterr().out
    assert "damping ratio of the loop mode" in out and "f [Hz] | kd = 0 N s/m" in out
    assert len([line for line in out.splitlines() if line.split("|")[0].strip() in ("10", "300")]) == 2


def test_stuck_step_plants_prints_its_counts(capsys):
    from experiments import stuck_step_plants

    assert stuck_step_plants.main(["--samples", "2", "--gains", "0", "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert "2 plants of x_cubic_5mms_plants.toml" in out
    assert "pid-karnopp  stick_gain 0" in out and "fat          stick_gain 0" in out and "of 2   p95" in out


def test_sweep_reading_counts_a_samples_csv(tmp_path, capsys):
    from experiments import sweep_reading

    head = "sample,label,plant.sigma2_pos,max_abs_error_m,steady_state_error_m,status\n"
    rows = [(0, "fat", 2.0, 25e-6, 0.0), (0, "pid-karnopp", 2.0, 30e-6, 2e-6),
            (1, "fat", 4.0, 5e-6, 0.0), (1, "pid-karnopp", 4.0, 20e-6, 0.0),
            (2, "fat", 3.5, 12e-6, 0.0), (2, "pid-karnopp", 3.5, 10e-6, 0.0)]
    csv = tmp_path / "samples.csv"
    csv.write_text(head + "".join(f"{s},{lb},{sig!r},{e!r},{ss!r},ok\n" for s, lb, sig, e, ss in rows)
                   + "3,fat,1.0,,,RuntimeError: x\n3,pid-karnopp,1.0,1e-05,0.0,ok\n")
    assert sweep_reading.main([str(csv)]) == 0
    out = capsys.readouterr().out
    assert "samples with both controllers ok: 3" in out
    assert "FAT's max |e| smaller than the PID's: 2" in out
    assert "FAT above 20 um: 1, plant.sigma2_pos at most 2.00 N s/m" in out
    assert "more than 1 um from rest at the end: FAT 0, PID 1" in out


def test_honest_comparisons_draws_the_stored_cases_and_runs_a_tiny_set(tmp_path, capsys):
    """experiments/honest_comparisons (a package): its generator draws the cases stored with the results the docs
    quote (the same seeds, the same cases), a run of two of them reproduces the stored records, and the
    commands print their headings."""
    import json
    from dataclasses import asdict

    from experiments.honest_comparisons import __main__ as hc, cases

    doc = ast.get_docstring(ast.parse((ROOT / "experiments" / "honest_comparisons" / "__init__.py").read_text()))
    assert "Quoted in" in doc and "docs/" in doc
    stored = json.loads((ROOT / "experiments" / "honest_comparisons" / "results" / "heldout2_final.json").read_text())
    drawn = [json.loads(json.dumps(asdict(c))) for c in cases.generate("heldout2")]
    assert len(drawn) == len(stored["cases"]) == 60
    assert drawn[:4] == [stored["cases"][n] for n in list(stored["cases"])[:4]]
    assert [c["name"] for c in drawn] == list(stored["cases"])

    assert hc.main(["list", "--set", "heldout2"]) == 0
    listed = capsys.readouterr().out
    assert listed.splitlines()[0].startswith("h000 x cubic 6.1mm/s 3.1/0.0mm 0.912/0.912") and "60 cases" in listed

    out = tmp_path / "heldout2_final.json"
    # the stored records are the FAT before the move table (docs/controllers.md 4.11): move_gain = 0, with Table 1's
    # feedback and the default damping estimate (the committed rows' tuned feedback came later, 4.13, 4.14)
    assert hc.main(["run", "--set", "heldout2", "--law", "fat", "--fat", "move_gain=0", "--fat", "k0=8000", "--fat",
                    "k1=4", "--fat", "Q11=1.5e6", "--fat", "f_vd=150", "--fat", "hold_release=0", "--only", "h000", "--only", "h020", "--out", str(out)]) == 0
    run = json.loads(out.read_text())
    assert list(run["results"]) == [n for n in stored["cases"] if n.startswith(("h000", "h020"))]
    for name, r in run["results"].items():  # the stored records are this code's (to 1e-3 um)
        want = stored["results"][name]["fat"]
        assert r["fat"]["max"] == pytest.approx(want["max"], abs=1e-3)
        assert r["fat"]["moves"] == pytest.approx(want["moves"], abs=1e-3)
    capsys.readouterr()
    assert hc.main(["score", str(out)]) == 0
    scored = capsys.readouterr().out
    assert "T2  repeat, mean(last 3) / move 1:   0/1" in scored and "T3b rest <= 0.3 um" in scored
    assert hc.main(["tables", "--results", str(tmp_path)]) == 0
    assert "heldout2_final.json: geometric mean over the mismatch and repeat cases" in capsys.readouterr().out
