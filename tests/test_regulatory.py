"""The regulation's criteria on hand-made outcomes, and the report from tracked plan_eval runs."""

import math

import pandas as pd
import pytest

from pipeline.regulatory import CriteriaError, cell_outcomes, failures, matrix, summary, target_checks, verdicts


def episodes(rows):
    """Episode rows as plan_eval writes them: (configuration, mu, cell, collided, must_avoid)."""
    out = []
    for configuration, mu, cell, collided, must in rows:
        gap, decel = cell.split("_")
        out.append({"configuration": configuration, "family": "ncap_ccrb", "cell": cell, "success": not collided,
                    "collision": "at_fault" if collided else "", "friction_coefficient": mu, "must_avoid": must,
                    "cell.headway_m": float(gap[3:]), "cell.target_decel_mps2": float(decel[1:]), "ttb_min_s": 0.5})  # fmt: skip
    return pd.DataFrame(out)


CELLS = ["gap12_a2", "gap12_a6", "gap40_a2", "gap40_a6"]
#                 C&C collides in:       mine collides in:      keep collides in:
OUTCOMES = {"cc_driver": {"gap12_a2", "gap12_a6"}, "mine": {"gap12_a6", "gap40_a6"}, "keep": set(CELLS)}
MUST = {"gap40_a2": True, "gap40_a6": True, "gap12_a2": False, "gap12_a6": ""}  # "": no rule for the cell


def judged(wet_mine=None):
    rows = [(c, 1.0, cell, cell in hits, MUST[cell]) for c, hits in OUTCOMES.items() for cell in CELLS]
    wet = {**OUTCOMES, "mine": wet_mine if wet_mine is not None else {"gap12_a2", "gap12_a6"}}
    rows += [(c, 0.6, cell, cell in hits, MUST[cell]) for c, hits in wet.items() for cell in CELLS]
    return verdicts(cell_outcomes(episodes(rows)), "cc_driver")


def test_a_cell_the_cc_model_avoids_and_a_configuration_does_not_is_a_failure_by_name():
    j = judged()
    lost = failures(j[j["road"] == "dry"], "mine")
    assert lost[["family", "cell"]].values.tolist() == [["ncap_ccrb", "gap40_a6"]]  # C&C avoids it, mine collides
    dry = summary(j).set_index(["road", "configuration"]).loc["dry"]
    assert dry.loc["mine"][["cells", "avoided", "preventable", "failures", "extra"]].tolist() == [4, 2, 2, 1, 1]
    assert dry.loc["cc_driver"]["failures"] == 0 and dry.loc["keep"]["failures"] == 2


def test_must_avoid_cells_are_counted_whatever_the_reference_did_and_no_rule_is_not_false():
    j = judged()
    dry = summary(j).set_index(["road", "configuration"]).loc["dry"]
    assert dry.loc["mine"]["must_avoid"] == 2 and dry.loc["mine"]["must_avoid_collisions"] == 1
    cell = j[(j["cell"] == "gap12_a6") & (j["configuration"] == "mine") & (j["road"] == "dry")].iloc[0]
    assert math.isnan(cell["must_avoid"]) and not cell["must_avoid_collision"]


def test_must_avoid_read_back_from_csv_files_joined_with_a_grid_without_the_rule_keeps_its_cells(tmp_path):
    """A grid with the rule (True / False) and one without it (empty) read back from their
    episodes.csv files and joined (the one without first): pandas makes the column 1.0 / 0.0 / NaN,
    and the cells with the rule are still told apart."""
    with_rule = episodes([("keep", 1.0, "gap40_a2", True, True), ("keep", 1.0, "gap12_a2", True, False)])
    without = episodes([("keep", 1.0, "gap40_a6", True, "")]).assign(family="r157_cut_out")
    frames = []
    for k, frame in enumerate((without, with_rule)):  # the empty column first: pandas makes the join float
        frame.to_csv(tmp_path / f"{k}.csv", index=False)
        frames.append(pd.read_csv(tmp_path / f"{k}.csv", keep_default_na=False, na_values=[""]))
    out = cell_outcomes(pd.concat(frames, ignore_index=True)).set_index("cell")["must_avoid"]
    assert out["gap40_a2"] is True and out["gap12_a2"] is False and math.isnan(out["gap40_a6"])


def test_the_targets_dry_no_loss_and_more_wet_at_least_as_many_and_the_baseline():
    j = judged()
    checks = {(c["road"], c["what"].split()[0]): c for c in target_checks(summary(j), j, "mine", "cc_driver", "keep")}
    assert checks[("dry", "no")]["met"] is False and checks[("dry", "no")]["measured"] == "1 of 2 lost"
    assert checks[("dry", "strictly")]["met"] is False and checks[("dry", "strictly")]["measured"] == "2 against 2"
    assert checks[("wet", "at")]["met"] is True
    assert checks[("dry", "keep")]["met"] is True and checks[("dry", "keep")]["measured"] == "2 of 2"
    worse = judged(wet_mine={"gap12_a2", "gap12_a6", "gap40_a2"})
    wet = [c for c in target_checks(summary(worse), worse, "mine", "cc_driver", "keep") if c["road"] == "wet" and "least" in c["what"]]
    assert wet[0]["met"] is False and wet[0]["measured"] == "1 against 2"


def test_the_matrix_spans_the_two_main_axes():
    m = matrix(judged(), "dry", "ncap_ccrb", "mine", ("headway_m", "target_decel_mps2"))
    entry = m.set_index(["headway_m", "target_decel_mps2"])
    assert entry.loc[(40.0, 6.0)].tolist() == [0, 1, 1] and entry.loc[(12.0, 2.0)].tolist() == [1, 1, 0]


def test_the_page_names_each_lost_cell_and_draws_a_matrix_per_road(tiny, tmp_path):
    from pipeline.config import validate
    from stages.regulatory_report import build

    app = validate(tiny("regulatory_report", "regulatory.candidates=[mine]"))
    body, figures, checks = build(judged(), app, tmp_path, tmp_path)
    dry = body[: body.index("## Wet road")]
    assert "- `mine` (1):\n  - ncap_ccrb (1): gap40_a6 (at_fault)\n" in dry and "- `cc_driver` (0): none" in dry
    assert "| 6 | 0/1 | 0/1! |" in dry  # decel 6 m/s^2: both collide, and at gap 40 the C&C model did not
    assert [f.name for f in figures] == ["regulatory_dry.png", "regulatory_wet.png"] and all(f.exists() for f in figures)
    assert {c["candidate"] for c in checks} == {"mine"} and any(not c["met"] for c in checks)


def test_a_missing_reference_or_a_cell_run_twice_is_refused_naming_the_key():
    rows = episodes([("mine", 1.0, "gap12_a2", True, "")])
    with pytest.raises(CriteriaError, match=r"^regulatory\.reference: no runs of configuration 'cc_driver'"):
        verdicts(cell_outcomes(rows), "cc_driver")
    rows = episodes([("cc_driver", 1.0, "gap12_a2", True, ""), ("mine", 1.0, "gap12_a2", True, ""), ("mine", 0.6, "gap12_a2", True, "")])
    with pytest.raises(CriteriaError, match=r"^regulatory\.reference: 'cc_driver' has no outcome for ncap_ccrb/gap12_a2 on the wet road"):
        verdicts(cell_outcomes(rows), "cc_driver")
    twice = episodes([("mine", 1.0, "gap12_a2", True, ""), ("mine", 1.0, "gap12_a2", False, "")])
    with pytest.raises(CriteriaError, match="more than once"):
        cell_outcomes(twice)


@pytest.mark.slow
def test_the_report_from_tracked_runs(tiny, tmp_path):
    """Three configurations on a two-cell CCRb grid, tracked in MLflow: the report reads their
    episodes.csv back, names the cell lost against the C&C model and publishes the page with the
    results header and one figure per road."""
    from pipeline.reporting.results import HEADER_KEYS
    from stages import plan_eval, regulatory_report

    grid = ["scenario=ncap_ccrb", "scenario.ncap_ccrb.speed_kph.values=[50]", "scenario.ncap_ccrb.headway_m.values=[12,40]",
            "scenario.ncap_ccrb.target_decel_mps2.values=[6]"]  # fmt: skip
    for name in ("cc_driver", "keep", "brake"):
        plan_eval.run(tiny("plan_eval", *grid, f"+configuration={name}", tracking=True, run=f"eval-{name}"))
    docs = tmp_path / "docs"
    out = regulatory_report.run(tiny("regulatory_report", "regulatory.experiments=[crash-avoidance]", "regulatory.candidates=[brake]",
                                     f"regulatory.results_dir={docs}", tracking=True, run="report"))  # fmt: skip
    page = (docs / "regulatory.md").read_text()
    for key in HEADER_KEYS:
        assert f"- {key}:" in page
    cells = pd.read_csv(tmp_path / "report" / "cells.csv")
    cc = cells[cells["configuration"] == "cc_driver"].set_index("cell")["collided"]
    brake = cells[cells["configuration"] == "brake"].set_index("cell")["collided"]
    lost = sorted(c for c in cc.index if not cc[c] and brake[c])
    assert f"- `brake` ({len(lost)}): " + (", ".join(f"ncap_ccrb/{c} (at_fault)" for c in lost) or "none") in page
    assert (docs / "regulatory_dry.png").exists() and out["runs"] == 3 and out["cells"] == 6


def test_a_road_lists_only_the_configurations_run_on_it(tmp_path):
    """A configuration evaluated on the dry road only is not reported on the wet one as losing
    no cell."""
    from types import SimpleNamespace

    from pipeline.config import RegulatoryConfig
    from stages.regulatory_report import build

    rows = [(c, 1.0, cell, cell in hits, MUST[cell]) for c, hits in OUTCOMES.items() for cell in CELLS]
    rows += [(c, 0.6, cell, cell in OUTCOMES[c], MUST[cell]) for c in ("cc_driver", "mine") for cell in CELLS]
    j = verdicts(cell_outcomes(episodes(rows)), "cc_driver").assign(run_id="r")
    body, figures, _ = build(j, SimpleNamespace(regulatory=RegulatoryConfig(candidates=["mine"])), tmp_path, tmp_path)
    dry, wet = body.split("## Wet road")
    assert "- `keep` (2):\n" in dry and "`keep`" not in wet and "- `mine` (1):\n" in wet
    assert [f.name for f in figures] == ["regulatory_dry.png", "regulatory_wet.png"]
