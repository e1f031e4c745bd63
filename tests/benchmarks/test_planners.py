"""benchmarks/planners.py: every named configuration composes with the hard preset; the
targets are judged from the rows; runs merge only when measured on the same episodes."""

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

import pipeline.config  # noqa: F401  (registers the config schema Hydra composes against)
from benchmarks.planners import CONFIGS, merged_rows, pareto_front, pareto_plot, objective_of, optimizer_of, preset_overrides, target_lines, with_experiments
from tests.conftest import CONF_DIR


@pytest.mark.parametrize("name", list(CONFIGS))
def test_every_configuration_composes_on_the_hard_preset(name):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("plan_eval", with_experiments([*preset_overrides("hard"), *CONFIGS[name], "predictor=linreg"]))
    assert cfg.scenario.traffic_vehicles == 8 and cfg.planner.name
    optimizer = cfg.planner.optimizer._target_.rsplit(".", 1)[1]  # RandomShooting, CEM, ICEM, MPPI
    assert optimizer_of(name) == {"RandomShooting": "random_shooting"}.get(optimizer, optimizer.lower())


def row(config, predictor, success, evaluations=780.0, p99=10.0, outcomes=None):
    return {"config": config, "predictor": predictor, "speed": 25.0, "success_rate": success, "decision_ms_p99": p99,
            "model_evaluations_per_decision": evaluations, "outcomes": outcomes or [True] * 10}  # fmt: skip


def test_the_icem_target_is_judged_against_each_random_shooting_row_even_without_the_papers():
    rows = [row("long_horizon_env", "fcn", 0.60), row("long_horizon_small_env", "fcn", 0.55, 260.0), row("icem_small_env", "fcn", 0.63, 256.0)]
    lines = target_lines(rows, [25.0], ["fcn"])
    assert any("(long_horizon_env) 60.0%" in line and line.endswith("yes (icem_small_env)") for line in lines)  # 256 <= 780 / 3
    assert any("(long_horizon_small_env) 55.0%" in line and line.endswith("evaluations: NO") for line in lines)  # 256 > 260 / 3
    rows[0]["success_rate"] = 0.64  # better than iCEM: missed
    assert any("(long_horizon_env) 64.0%" in line and line.endswith("evaluations: NO") for line in target_lines(rows, [25.0], ["fcn"]))
    assert not any("vs paper" in line for line in lines)  # no paper/linreg row: that target is not judged


def test_the_icem_target_holds_icem_only_against_random_shooting_with_the_same_objective():
    # paper has no envelope (it spins the car): its 0.3% is not what iCEM with the envelope must reach
    rows = [row("paper", "linreg", 0.003, 90.0), row("paper_env", "linreg", 0.55, 90.0), row("icem_third_env", "linreg", 0.44, 30.0)]
    lines = [line for line in target_lines(rows, [25.0], ["linreg"]) if "iCEM" in line]
    assert len(lines) == 1 and "(paper_env) 55.0%" in lines[0] and lines[0].endswith("evaluations: NO")
    assert objective_of("paper") != objective_of("paper_env") == objective_of("icem_third_env") == objective_of("paper_small_env")
    assert objective_of("long_horizon_env") == objective_of("icem_small_env") != objective_of("long_horizon")


def test_the_first_target_needs_points_p_value_and_p99():
    paper = row("paper", "linreg", 0.1, 90.0, 2.0, [True] + [False] * 19)
    best = row("long_horizon_cem_env", "fcn", 0.9, 1980.0, 24.4, [True] * 18 + [False] * 2)
    (line,) = target_lines([paper, best], [25.0], ["linreg", "fcn"])
    assert "+80.0 points (target >= +10: yes)" in line and "(target < 0.01: yes)" in line and "(target <= 20: NO)" in line


def test_over_the_time_budget_the_best_within_it_is_judged_too():
    """The best configuration's p99 is over 20 ms: the best of those within it is judged on the
    same three conditions, with its paired test against the best; the paper's own row is not
    a candidate."""
    paper = row("paper", "linreg", 0.1, 90.0, 2.0, [True] + [False] * 19)
    best = row("long_horizon_cem_env", "fcn", 0.9, 1980.0, 24.4, [True] * 18 + [False] * 2)
    fast = row("long_horizon_cem2_env", "fcn", 0.85, 1380.0, 13.0, [True] * 17 + [False] * 3)
    slow_too = row("long_horizon_cem_env", "lstm", 0.5, 1980.0, 40.0, [True] * 10 + [False] * 10)
    first, second = target_lines([paper, best, fast, slow_too], [25.0], ["linreg", "fcn", "lstm"])
    assert "best long_horizon_cem_env/fcn 90.0%" in first and "(target <= 20: NO)" in first
    assert second.startswith("  best within p99 <= 20 ms long_horizon_cem2_env/fcn 85.0%")
    assert "+75.0 points (target >= +10: yes)" in second and "(target <= 20: yes)" in second
    assert second.endswith("against the best: -5.0 points, McNemar p = 1")
    best["decision_ms_p99"] = 19.0  # the best is within the budget: one line
    assert len(target_lines([paper, best, fast], [25.0], ["linreg", "fcn"])) == 1


def written(path, *rows):
    for r in rows:
        r.setdefault("seeds", list(range(len(r["outcomes"]))))
        r.update({k: r.get(k, 0.0) for k in ("success_ci_low", "success_ci_high", "decision_ms_p50")})
    path.write_text(json.dumps(list(rows)))
    return path


def test_runs_on_the_same_episodes_merge_into_one_report(tmp_path):
    """Cells run as two jobs are judged together: the iCEM row of one file against the
    random-shooting row of the other."""
    a = written(tmp_path / "a.json", row("long_horizon_env", "fcn", 0.60))
    b = written(tmp_path / "b.json", row("icem_short_plan_env", "fcn", 0.63, 221.0))
    rows = merged_rows([a, b])
    assert [r["config"] for r in rows] == ["long_horizon_env", "icem_short_plan_env"]
    assert any("(long_horizon_env) 60.0%" in line and line.endswith("yes (icem_short_plan_env)") for line in target_lines(rows, [25.0], ["fcn"]))


def test_a_merge_of_other_episodes_a_cell_twice_or_a_corrupt_file_is_refused_naming_the_file(tmp_path):
    a = written(tmp_path / "a.json", row("long_horizon_env", "fcn", 0.60))
    other = written(tmp_path / "other.json", {**row("icem_short_plan_env", "fcn", 0.63, 221.0), "seeds": list(range(100, 110))})
    with pytest.raises(SystemExit, match=r"other\.json \(icem_short_plan_env/fcn at 25 m/s\) was measured on other episodes than .*a\.json"):
        merged_rows([a, other])
    again = written(tmp_path / "again.json", row("long_horizon_env", "fcn", 0.61))
    with pytest.raises(SystemExit, match=r"long_horizon_env/fcn at 25 m/s is in both .*a\.json and .*again\.json"):
        merged_rows([a, again])
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('[{"config": "paper"')
    with pytest.raises(SystemExit, match=r"cannot read .*corrupt\.json"):
        merged_rows([a, corrupt])
    no_ci = {k: v for k, v in row("paper", "linreg", 0.1).items() if k != "success_ci_low"}
    (tmp_path / "rows.json").write_text(json.dumps([{**no_ci, "seeds": list(range(10))}]))
    with pytest.raises(SystemExit, match=r"rows\.json is not a benchmarks.planners output"):
        merged_rows([a, tmp_path / "rows.json"])
    with pytest.raises(SystemExit, match=r"cannot read .*missing\.json"):
        merged_rows([tmp_path / "missing.json"])


def test_the_pareto_front_keeps_only_points_no_cheaper_one_matches(tmp_path):
    points = [(780.0, 0.75), (90.0, 0.02), (221.0, 0.82), (204.0, 0.80), (624.0, 0.83), (221.0, 0.70), (1980.0, 0.83)]
    assert pareto_front(points) == [(90.0, 0.02), (204.0, 0.80), (221.0, 0.82), (624.0, 0.83)]
    rows = [{**row(c, "fcn", y, x), "success_ci_low": y - 0.05, "success_ci_high": y + 0.05} for x, y, c in
            [(90.0, 0.02, "paper"), (221.0, 0.82, "icem_short_plan_env"), (624.0, 0.83, "short_plan_env")]]  # fmt: skip
    rows.append({**row("brake", "-", 0.38, None), "success_ci_low": 0.33, "success_ci_high": 0.44})
    pareto_plot(rows, tmp_path / "front.png")
    assert (tmp_path / "front.png").stat().st_size > 10_000


def test_a_crash_while_plotting_leaves_the_previous_plot_whole_and_no_temporary_file(tmp_path, monkeypatch):
    import benchmarks.planners as bench

    out = tmp_path / "bench.json"
    rows = [{**row("long_horizon_env", "fcn", 0.6), "seeds": list(range(10)), "success_ci_low": 0.3, "success_ci_high": 0.8, "decision_ms_p50": 1.0}]
    bench.report(rows, [25.0], ["fcn"], out)
    before = out.with_suffix(".png").read_bytes()

    def broken(rows, path):
        Path(path).write_bytes(b"half a png")
        raise RuntimeError("injected")

    monkeypatch.setattr(bench, "pareto_plot", broken)
    with pytest.raises(RuntimeError, match="injected"):
        bench.report(rows, [25.0], ["fcn"], out)
    assert out.with_suffix(".png").read_bytes() == before
    assert json.loads(out.read_text())[0]["config"] == "long_horizon_env"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.json", "bench.png"]
