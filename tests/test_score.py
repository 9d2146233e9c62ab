"""`pztsim score` and pztsim.score: a suite file runs for every controller, its targets are counted from the
runs' own metrics, the card is written whole, and a mistake in a suite names the file and the key."""

import json

import pytest

import pztsim
from conftest import ROOT
from pztsim.cli import main
from pztsim.score import Case, Suite, compact_markdown, targets
from pztsim.units import UM

X5 = ROOT / "scenarios" / "x_cubic_5mms.toml"
XY = ROOT / "scenarios" / "xy_square_5mm_5mms.toml"


def _metrics(first, later, rest=0.0, moves=None, repeats=None):
    m = {"max_abs_error_m": max(first, later) * UM, "first_move_max_error_m": first * UM,
         "later_moves_max_error_m": later * UM, "transfer_max_error_m": later * UM,
         "repeat_mean_error_m": None if repeats is None else repeats * UM, "steady_state_error_m": rest * UM,
         "control_tv_V_per_s": 1.0, "max_contour_error_m": None}
    if moves is not None:
        m["moves"] = [{"max_abs_error_m": e * UM} for e in moves]
    return m


def test_the_targets_count_the_cases_of_their_kind_and_name_each_miss():
    """The targets on hand-made rows: each target reads only its kind, counts 'ok of n' and names the case, the
    value and the ratio it missed by; the repeats' targets read only the cases that have repeats."""
    scn = pztsim.load_scenario(X5)
    cases = [Case("m-learns", "mismatch", scn), Case("m-no", "mismatch", scn), Case("m-2", "mismatch", scn),
             Case("nom", "nominal", scn), Case("rep", "repeat", scn, goal=0.5)]
    suite = Suite(X5, "t", "", ["pid", "fat", "frozen", "tuned"], "fat", "frozen", "tuned", cases, ["pid"])
    rows = {
        "m-learns": {"fat": _metrics(10, 4, repeats=3), "frozen": _metrics(10, 10, repeats=10),
                     "pid": _metrics(12, 8, repeats=8), "tuned": _metrics(12, 8, repeats=5)},
        "m-no": {"fat": _metrics(12, 12, rest=0.4, repeats=9), "frozen": _metrics(10, 10, repeats=10),
                 "pid": _metrics(9, 9, repeats=9), "tuned": _metrics(9, 9, repeats=9)},
        "m-2": {"fat": _metrics(10, 10.5), "frozen": _metrics(10, 10), "pid": _metrics(9, 9),
                "tuned": _metrics(9, 9)},  # two moves: a transfer, no repeats
        "nom": {"fat": _metrics(3, 3.2), "frozen": _metrics(3, 3.0), "pid": _metrics(3, 3),
                "tuned": _metrics(2, 2.5)},  # +0.2 um: within; 3.2 > 1.1 x 2.5
        "rep": {"fat": _metrics(10, 6, moves=[10, 6, 5, 5, 4]), "frozen": _metrics(10, 10), "pid": _metrics(9, 9),
                "tuned": _metrics(9, 9)},
    }
    got = {t.name: t for t in targets(suite, rows)}
    transfer = got["mismatch, transfer: fat <= 1.1 x frozen"]
    assert (transfer.count, transfer.met) == ("2 of 3", False)
    assert transfer.misses == ["m-no: 12.0 µm = 1.20 x frozen (10.0 µm)"]
    assert got["mismatch, transfer: fat <= 1.3 x frozen"].count == "3 of 3"
    assert got["mismatch, repeats: fat <= 0.5 x frozen"].count == "1 of 2"  # 0.3 and 0.9; m-2 has no repeats
    assert got["mismatch, repeats: median of fat / frozen"].count == "0.60 over 2"
    assert got["mismatch, repeats: fat <= 0.75 x pid"].misses == ["m-no: 9.0 µm = 1.00 x pid (9.0 µm)"]
    assert got["mismatch, repeats: fat <= 0.75 x tuned"].count == "1 of 2"  # 3 / 5 = 0.6 ok
    assert got["nominal: fat <= frozen + 0.3 µm"].met
    assert got["nominal: fat <= 1.1 x tuned"].misses == ["nom: 3.2 µm = 1.28 x tuned (2.5 µm)"]
    repeat = got["repeat: fat's mean of the last 3 moves <= goal x move 1"]
    assert (repeat.count, repeat.met) == ("1 of 1", True)  # (5 + 5 + 4) / 3 / 10 = 0.47
    rest = next(t for t in got.values() if t.name.startswith("rest"))
    assert (rest.count, rest.misses) == ("4 of 5", ["m-no: 0.40 µm"])


def test_a_target_without_a_case_of_its_kind_is_not_listed():
    """A user's suite of X-Y contour cases only: the contour and rest targets are counted; the mismatch,
    repeat and nominal targets have no case and are left out, not printed as "MISSED 0 of 0"."""
    scn = pztsim.load_scenario(XY)
    suite = Suite(XY, "t", "", ["fat", "frozen", "tuned"], "fat", "frozen", "tuned", [Case("c", "contour", scn)], [])
    rows = {"c": {k: dict(_metrics(5, 5), max_contour_error_m=e * UM)
                  for k, e in (("fat", 4.0), ("frozen", 5.0), ("tuned", 3.0))}}
    got = {t.name: t.count for t in targets(suite, rows)}
    assert got == {"contour: fat <= 1.1 x frozen (max contour error)": "1 of 1",
                   "rest: fat's error at rest <= 0.3 µm (true position with encoder noise)": "1 of 1"}


def test_the_family_table_gives_each_familys_count_and_median_ratios():
    """Per family: the cases with a ratio, the median ratio of the transfer and of the repeats' mean to each
    other row (range too); a case without repeats counts only in the transfer; the compact card lists the
    families, not their cases, and at most 3 misses per target."""
    from pztsim.score import Scorecard, family_table

    scn = pztsim.load_scenario(X5)
    cases = [Case("a", "mismatch", scn, family="offset"), Case("b", "mismatch", scn, family="offset"),
             Case("c", "mismatch", scn, family="offset"), Case("d", "mismatch", scn, family="drift"),
             Case("e", "mismatch", scn, family="drift"), Case("nom", "nominal", scn)]
    suite = Suite(X5, "t", "", ["tuned", "fat", "frozen"], "fat", "frozen", "tuned", cases)
    rows = {"a": {"fat": _metrics(9, 12, repeats=4), "frozen": _metrics(9, 10, repeats=8),
                  "tuned": _metrics(3, 3, repeats=2)},
            "b": {"fat": _metrics(9, 6, repeats=3), "frozen": _metrics(9, 10, repeats=10),
                  "tuned": _metrics(3, 3, repeats=3)},
            "c": {"fat": _metrics(9, 20), "frozen": _metrics(9, 10), "tuned": _metrics(3, 4)},
            "d": {"fat": _metrics(9, 9, repeats=1), "frozen": _metrics(9, 9, repeats=4),
                  "tuned": _metrics(3, 3, repeats=1)},
            "e": {"fat": _metrics(9, 9, repeats=2), "frozen": _metrics(9, 9, repeats=4),
                  "tuned": _metrics(3, 3, repeats=1)},
            "nom": {"fat": _metrics(1, 1), "frozen": _metrics(1, 1), "tuned": _metrics(1, 1)}}
    card = Scorecard(suite, rows, suite.controllers, targets(suite, rows))
    offset, drift = family_table(card)
    assert (offset["family"], offset["cases"], drift["family"]) == ("offset", 3, "drift")
    assert offset["transfer"]["frozen"] == pytest.approx((3, 1.2, 0.6, 2.0))  # 12/10, 6/10, 20/10
    assert offset["repeats"]["frozen"] == pytest.approx((2, 0.4, 0.3, 0.5))  # c has no repeats
    assert offset["repeats"]["tuned"] == pytest.approx((2, 1.5, 1.0, 2.0))
    assert drift["repeats"]["frozen"] == pytest.approx((2, 0.375, 0.25, 0.5))
    compact = compact_markdown(card)
    assert "| a |" not in compact and "| nom | nominal |" in compact
    assert "| offset | 3 | 1.20 (0.60-2.00, 3) |" in compact
    # a, b, d and e miss fat <= 0.75 x tuned: the compact card names the first three
    miss = next(line for line in compact.splitlines() if line.startswith("- mismatch, repeats: fat <= 0.75 x tuned"))
    assert miss.count(" x tuned (") == 3 and miss.endswith("d: 1.0 µm = 1.00 x tuned (1.0 µm); and 1 more (scorecard.md)")
    assert card.markdown().count("e: 2.0 µm = 2.00 x tuned (1.0 µm)") == 1  # the full card names every miss


def _suite(tmp_path, body):
    path = tmp_path / "suite.toml"
    path.write_text('name = "mini"\ncontrollers = ["pid-karnopp", "fat", "fat-frozen"]\nadaptive = "fat"\n'
                    'ablation = "fat-frozen"\nbaseline = "pid-karnopp"\n' + body)
    return path


MINI = f"""
[[case]]
name = "x5"
scenario = "{X5}"

[[case]]
name = "x5+12%"
scenario = "{X5}"
kind = "mismatch"
friction = 1.12
"""


def test_a_suite_runs_every_controller_and_writes_its_card(tmp_path):
    """The plain back end (the same components without FMI): every case runs its scored rows; the card's
    numbers are the runs' own (the mismatch case's plant has 1.12 x the friction: the ablation's error grows)."""
    card = pztsim.score(_suite(tmp_path, MINI), backend="plain", out=tmp_path / "out")
    assert list(card.rows) == ["x5", "x5+12%"] and set(card.rows["x5"]) == {"pid-karnopp", "fat", "fat-frozen"}
    nominal = pztsim.run(X5, backend="plain").runs
    for label in card.labels:
        assert card.rows["x5"][label]["max_abs_error_m"] == nominal[label].metrics["max_abs_error_m"]
    assert card.rows["x5+12%"]["fat-frozen"]["max_abs_error_m"] > 2 * card.rows["x5"]["fat-frozen"]["max_abs_error_m"]
    folder = tmp_path / "out" / "score_mini"
    assert card.folder == folder and sorted(p.name for p in folder.iterdir()) == ["scorecard.json", "scorecard.md",
                                                                                   "scorecard.png"]
    saved = json.loads((folder / "scorecard.json").read_text())
    # the transfer (2), nominal (2) and rest targets: two-move cases have no repeats, so no repeat target
    assert saved["cases"]["x5+12%"]["kind"] == "mismatch" and len(saved["targets"]) == 5
    compact = compact_markdown(card).splitlines()
    assert compact[0] == "| case | kind | pid-karnopp | fat | fat-frozen |"
    first, later = (card.rows["x5"]["fat"][k] / UM for k in ("first_move_max_error_m", "later_moves_max_error_m"))
    assert compact[2].startswith(f"| x5 | nominal | ") and f"| {first:.1f} / {later:.1f} |" in compact[2]


@pytest.mark.fmu
def test_the_auto_back_end_scores_as_the_fmu_back_end_with_a_users_fmu(tmp_path, project_fmus, pgain_fmu):
    """score's default back end ("auto", pztsim/runner.py): the project's laws on the plain back end, a user's FMU
    through fmpy beside them; every row's metrics equal the all-FMU scorecard's."""
    suite = pztsim.load_suite(_suite(tmp_path, MINI))
    mine = {"mine": (pgain_fmu, {})}
    auto = pztsim.score(suite, controllers=mine, fmu_dir=project_fmus, plots=False)
    fmu = pztsim.score(suite, controllers=mine, fmu_dir=project_fmus, backend="fmu", plots=False)
    assert set(auto.rows) == set(fmu.rows) == {"x5", "x5+12%"}
    for case, row in fmu.rows.items():
        assert set(auto.rows[case]) == set(row) == {"pid-karnopp", "fat", "fat-frozen", "mine"}
        for label, metrics in row.items():
            assert isinstance(metrics, dict), (case, label, metrics)  # ran, not a failed row
            drop = ("wall_s",)  # the run's own wall time
            assert {k: v for k, v in auto.rows[case][label].items() if k not in drop} == \
                {k: v for k, v in metrics.items() if k not in drop}, (case, label)


@pytest.mark.fmu
def test_a_users_fmu_that_fails_fails_its_own_cells_only(tmp_path, project_fmus, pgain_fmu):
    """A user's FMU that fails mid-run (fail_at: its doStep returns fmi2Discard at 0.5 s): the case's row was
    {every label: that error}, so the project's baseline counted as failed, silently, and the targets were computed
    on it.  Each run is its own cell now."""
    suite = pztsim.load_suite(_suite(tmp_path, MINI))
    card = pztsim.score(suite, controllers={"mine": (pgain_fmu, {"fail_at": 0.5})}, fmu_dir=project_fmus,
                        plots=False)
    plain = pztsim.score(suite, backend="plain", plots=False)
    for case, row in card.rows.items():
        assert isinstance(row["mine"], str) and "fmi2DoStep failed with status discard" in row["mine"], row["mine"]
        for label in ("pid-karnopp", "fat", "fat-frozen"):
            assert row[label]["max_abs_error_m"] == plain.rows[case][label]["max_abs_error_m"], (case, label)


@pytest.mark.parametrize("body, match", [
    ('\n[[case]]\nname = "a"\nscenario = "nowhere.toml"\n', r"suite\.toml: \[\[case\]\] a scenario: expected the path"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nkind = "nomial"\n', r"\[\[case\]\] a kind: expected one of"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nfriction = -1\n', r"\[\[case\]\] a friction"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nkind = "repeat"\n', r"\[\[case\]\] a goal"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nfrictoin = 1.1\n', r"frictoin"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\n[case.plant]\nM = 200.0\n', r"\[\[case\]\] a: .*M"),
    # the per-parameter factors of scale.plant (a two-axis scenario: scale.axes.<axis>.plant)
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nscale.plant = {{ Fc_poz = 1.1 }}\n',
     r"\[\[case\]\] a scale\.plant\.Fc_poz: expected a parameter of the plant"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nscale.plant = {{ Fc_pos = "x" }}\n',
     r"\[\[case\]\] a scale\.plant\.Fc_pos: expected a finite number"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nscale.axes.x.plant = {{ Fc_pos = 1.1 }}\n',
     r"\[\[case\]\] a scale: expected a table with one key, plant"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nscale.plant = {{ sigma1_vd = 2.0 }}\n',
     r"scale\.plant\.sigma1_vd: expected a parameter whose value in the scenario is not 0"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nfriction = 1.1\nscale.plant = {{ Fc_pos = 1.1 }}\n',
     r"scale\.plant\.Fc_pos: expected a parameter that friction or \[case\.plant\] does not set as well"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nscale.plant = {{ Fc_pos = -1.0 }}\n', r"\[\[case\]\] a: .*Fc_pos"),
    (f'\n[[case]]\nname = "a"\nscenario = "{XY}"\nscale.axes.z.plant = {{ Fc_pos = 1.1 }}\n',
     r"scale\.axes\.z: expected an axis of the scenario \(x, y\)"),
    (f'\n[[case]]\nname = "a"\nscenario = "{X5}"\nfamily = 3\n', r"\[\[case\]\] a family: expected a non-empty"),
    (f'compare = ["pid-tuned"]\n[[case]]\nname = "a"\nscenario = "{X5}"\n', r"suite\.toml: compare: expected a list"),
])
def test_a_mistake_in_a_suite_names_the_file_and_the_key(tmp_path, body, match, capsys):
    path = _suite(tmp_path, body)
    with pytest.raises(pztsim.ScenarioError, match=match):
        pztsim.load_suite(path)
    assert main(["score", str(path), "--no-progress", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.fmu
def test_score_cli_scores_a_users_fmu_and_updates_the_readme_block(project_fmus, tmp_path, capsys):
    """`--controller LABEL=FMU --set LABEL.PARAM=VALUE`: a user's FMU (here the project's FAT file, run as any
    user FMU is: its own defaults and the --set values, no identified model) gets its own column; --update
    rewrites only the marked block."""
    one = _suite(tmp_path, f'\n[[case]]\nname = "x5"\nscenario = "{X5}"\n')
    readme = tmp_path / "README.md"
    readme.write_text("head\n<!-- score:begin -->\nold\n<!-- score:end -->\ntail\n")
    assert main(["score", str(one), "--fmu-dir", str(project_fmus), "--no-progress", "--no-plots",
                 "--out", str(tmp_path / "out"), "--controller", f"mine={project_fmus / 'FATController.fmu'}",
                 "--set", "mine.Qf_inv=0", "--update", str(readme)]) == 0
    saved = json.loads((tmp_path / "out" / "score_mini" / "scorecard.json").read_text())["cases"]["x5"]["runs"]
    assert 0 < saved["mine"]["max_abs_error_m"] < 1e-3 and saved["mine"]["steady_state_error_m"] < 1e-3
    text = readme.read_text()
    assert text.startswith("head\n<!-- score:begin -->\n| case | kind | pid-karnopp | fat | fat-frozen | mine |")
    assert text.endswith("<!-- score:end -->\ntail\n") and "old" not in text
    assert main(["score", str(one), "--controller", "fat=x.fmu"]) == 2  # no FMU there: one line, exit 2
    assert "--controller fat: no FMU at x.fmu" in capsys.readouterr().err
