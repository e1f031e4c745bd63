"""The main job's table (`pipeline.summary`): read from each evaluation's files, paired on the
same episodes, and refused (naming the file) when a file is missing or unreadable."""

import json

import pandas as pd
import pytest

from pipeline import summary
from pipeline.reporting.results import replace_block
from pipeline.stats import mcnemar_exact


def write_stage(root, stage, successes: dict[float, list[bool]], timing: dict | None = None):
    for job, (speed, outcomes) in enumerate(successes.items()):
        folder = root / stage / str(job)
        folder.mkdir(parents=True)
        rows = [{"seed": s, "family": "lead_brake", "speed": speed, "success": ok, "collision": None if ok else "lead", "steps": 100}
                for s, ok in enumerate(outcomes)]  # fmt: skip
        pd.DataFrame(rows).to_csv(folder / "episodes.csv", index=False)
        (folder / "metrics.json").write_text(json.dumps({"cav_peak_accel_mps2": 7.5}))
        (folder / "timing.json").write_text(json.dumps({"decision_ms_p50": 10.0, "decision_ms_p99": 20.0 + job, **(timing or {})}))


def test_the_table_pairs_every_row_with_the_paper_on_the_same_episodes(tmp_path):
    write_stage(tmp_path, "eval_paper", {15.0: [True, False, False, False], 25.0: [False] * 4})
    write_stage(tmp_path, "plan_eval_retrained", {15.0: [True] * 4, 25.0: [True, True, True, False]})
    write_stage(tmp_path, "plan_eval", {15.0: [True, True, False, False], 25.0: [False] * 4})
    text, episodes = summary.render(tmp_path)
    assert episodes == 8
    default = next(line for line in text.splitlines() if line.startswith("| default (escape"))
    # 6 episodes only the default avoided, none only the paper: +75 points, exact McNemar p = 2 / 2^6
    assert f"+75, p={mcnemar_exact(6, 0):.2g}" in default and "88% (" in default
    assert "| 100% | 75% |" in default  # per speed
    assert "| 0 / 1 / 0 / 0 / 0 |" in default  # one crash, into the lead car
    assert "| 10.0 / 21.0 |" in default  # the worst speed's decision times
    assert "Retraining: success 25% -> 88% on the same 8 episodes (5 won, 0 lost" in text
    assert "The oracle (a planner on copies of the simulator itself) is not in the main job" in text  # said when absent


def test_decision_times_say_how_busy_the_cores_were(tmp_path):
    """Decisions timed beside other work take longer: each row has the busiest run's busy cores
    of the machine's; a run that did not record them has "-"."""
    busy = {"episode_processes": 2, "cpus": 2}
    write_stage(tmp_path, "eval_paper", {15.0: [True, False], 25.0: [False, False]}, {**busy, "busy_cores": 1.0})
    write_stage(tmp_path, "plan_eval", {15.0: [True, True]}, {**busy, "busy_cores": 1.96})
    write_stage(tmp_path, "eval_brake", {15.0: [False, False]})
    lines = summary.render(tmp_path)[0].splitlines()
    assert "| cores busy |" in lines[0]
    assert "| 10.0 / 20.0 | 2.0 of 2 |" in next(line for line in lines if line.startswith("| default before retraining"))
    assert "| 10.0 / 21.0 | 1.0 of 2 |" in next(line for line in lines if line.startswith("| paper"))
    assert "| 10.0 / 20.0 | - |" in next(line for line in lines if line.startswith("| brake"))


@pytest.mark.parametrize(
    "timing, message",
    [
        ({"episode_processes": 0, "cpus": 2, "busy_cores": 1.0}, "episode_processes must be a whole number >= 1, got 0"),
        ({"episode_processes": 1.5, "cpus": 2, "busy_cores": 1.0}, "episode_processes must be a whole number >= 1, got 1.5"),
        ({"episode_processes": 1, "cpus": True, "busy_cores": 1.0}, "cpus must be a whole number >= 1, got True"),
        ({"episode_processes": 1, "cpus": 2, "busy_cores": "2"}, r"busy_cores must be a number from 0 to cpus \(2\), got '2'"),
        ({"episode_processes": 1, "cpus": 2, "busy_cores": 2.5}, r"busy_cores must be a number from 0 to cpus \(2\), got 2.5"),
        ({"episode_processes": 1, "busy_cores": 1.0}, r"busy_cores must be a number from 0 to cpus \(None\)"),
    ],
)
def test_a_bad_timing_context_is_refused_naming_the_file(tmp_path, timing, message):
    write_stage(tmp_path, "eval_paper", {15.0: [True]}, timing)
    with pytest.raises(summary.SummaryError, match=r"eval_paper/0/timing\.json: " + message):
        summary.render(tmp_path)


def test_a_row_on_fewer_episodes_is_compared_on_those_and_said_so(tmp_path):
    write_stage(tmp_path, "eval_paper", {15.0: [False] * 4})
    write_stage(tmp_path, "eval_oracle", {15.0: [True, True]})
    text, _ = summary.render(tmp_path)
    assert "(2 shared episodes)" in text and "oracle ran on a subset: 2 of the 4 episodes" in text


def test_missing_or_corrupt_results_are_refused_naming_the_file(tmp_path):
    with pytest.raises(summary.SummaryError, match="no evaluation results under"):
        summary.render(tmp_path)
    write_stage(tmp_path, "eval_paper", {15.0: [False] * 2})
    (tmp_path / "eval_paper/0/episodes.csv").unlink()
    with pytest.raises(summary.SummaryError, match=r"eval_paper/0/episodes\.csv: missing"):
        summary.render(tmp_path)
    (tmp_path / "eval_paper/0/episodes.csv").write_text("seed,speed\n0,15\n")
    with pytest.raises(summary.SummaryError, match=r"eval_paper/0: not plan_eval's results \(missing \['collision', 'success'\]"):
        summary.render(tmp_path)
    (tmp_path / "eval_paper/0/metrics.json").write_text("{not json")
    with pytest.raises(summary.SummaryError, match=r"eval_paper/0: unreadable results"):
        summary.render(tmp_path)


def test_a_generated_block_is_replaced_whole_and_needs_its_markers(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("intro\n<!-- t:start -->\nold\n<!-- t:end -->\nrest\n")
    replace_block(page, "t", "new\ntable")
    assert page.read_text() == "intro\n<!-- t:start -->\nnew\ntable\n<!-- t:end -->\nrest\n"
    page.write_text("no markers\n")
    with pytest.raises(ValueError, match="needs one"):
        replace_block(page, "t", "x")
    assert page.read_text() == "no markers\n"


def test_any_sweep_folders_tabulate_against_the_row_called_paper(tmp_path, capsys):
    write_stage(tmp_path, "a", {10.0: [True, True, True], 30.0: [True, False, True]})
    write_stage(tmp_path, "b", {10.0: [False, False, True], 30.0: [False, False, False]})
    summary.main(["--rows", f"default={tmp_path / 'a'}", f"paper={tmp_path / 'b'}"])
    out = capsys.readouterr().out
    default = next(line for line in out.splitlines() if line.startswith("| default"))
    assert f"+67, p={mcnemar_exact(4, 0):.2g}" in default and "| 100% | 67% |" in default
    assert "oracle" not in out.split("where to look")[0]  # the main job's notes are not about other folders
    with pytest.raises(SystemExit, match="expected label=folder"):
        summary.main(["--rows", "nolabel"])


def test_each_rows_group_is_its_own_table_paired_with_the_reference_label(tmp_path, capsys):
    write_stage(tmp_path, "all-on-a", {20.0: [True, True, True, True]})
    write_stage(tmp_path, "but-a-on-a", {20.0: [False, False, False, True]})
    write_stage(tmp_path, "all-on-b", {20.0: [False, False, True, True]})
    write_stage(tmp_path, "but-b-on-b", {20.0: [True, True, True, True]})
    summary.main(["--rows", f"all={tmp_path / 'all-on-a'}", f"all but a={tmp_path / 'but-a-on-a'}",
                  "--rows", f"all={tmp_path / 'all-on-b'}", f"all but b={tmp_path / 'but-b-on-b'}",
                  "--titles", "family a", "family b", "--reference", "all",
                  "--page", "held_out", "--results-dir", str(tmp_path / "pages"), "--command", "bash benchmarks/x.sh"])  # fmt: skip
    page = (tmp_path / "pages" / "held_out.md").read_text()
    a, b = page.split("### family a")[1].split("### family b")
    assert "vs all: points, McNemar p" in a
    assert "| all but a | 4 | 25% " in a and f"-75, p={mcnemar_exact(0, 3):.2g}" in a  # paired within its own table
    assert f"+50, p={mcnemar_exact(2, 0):.2g}" in b and "all but a" not in b
    assert "- Generated by: `bash benchmarks/x.sh`" in page and "### family b" in capsys.readouterr().out
    for k in (1, 2):  # each table's success against decision time, beside the page and linked from it
        figure = tmp_path / "pages" / f"held_out_pareto_{k}.png"
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({figure.name})" in page
    with pytest.raises(SystemExit, match="--titles: 1 given for 2"):
        summary.main(["--rows", f"all={tmp_path / 'all-on-a'}", "--rows", f"all={tmp_path / 'all-on-b'}", "--titles", "one"])


def test_a_page_names_every_argument_it_was_made_with(tmp_path):
    write_stage(tmp_path, "a", {20.0: [True, True]})
    write_stage(tmp_path, "b", {20.0: [True, False]})
    argv = ["--rows", f"base={tmp_path / 'a'}", f"other={tmp_path / 'b'}", "--reference", "base", "--titles", "one table",
            "--page", "named", "--results-dir", str(tmp_path / "pages")]  # fmt: skip
    summary.main(argv)
    page = (tmp_path / "pages" / "named.md").read_text()
    assert f"- Generated by: `python -m pipeline.summary {' '.join(argv[:6])} 'one table' {' '.join(argv[7:])}`" in page
    assert "vs base: points" in page  # the reference the command names is the one the table used


def test_metrics_tabulate_any_stages_runs_one_line_a_job(tmp_path, capsys):
    for job, (mse, rmse) in enumerate([(0.5, 0.02), (0.25, 0.01)]):
        (tmp_path / "train" / str(job)).mkdir(parents=True)
        (tmp_path / "train" / str(job) / "metrics.json").write_text(json.dumps({"cav_val_mse": mse, "cav_pos_rmse_1step_m": rmse, "rows": 7}))
    summary.main(["--rows", f"linreg={tmp_path / 'train' / '0'}", f"both={tmp_path / 'train'}", "--metrics", "cav_val_mse", "rows"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "| run | cav_val_mse | rows |"
    assert lines[2:5] == ["| linreg | 0.5 | 7 |", "| both [0] | 0.5 | 7 |", "| both [1] | 0.25 | 7 |"]
    with pytest.raises(SystemExit, match=r"train/1/metrics\.json: no hdv_val_mse"):
        summary.main(["--rows", f"x={tmp_path / 'train' / '1'}", "--metrics", "hdv_val_mse"])
    with pytest.raises(SystemExit, match="no run with a metrics.json"):
        summary.main(["--rows", f"x={tmp_path / 'nothing'}", "--metrics", "cav_val_mse"])


def test_a_model_based_row_counts_its_model_evaluations_per_decision(tmp_path):
    write_stage(tmp_path, "eval_paper", {15.0: [False, True]})
    write_stage(tmp_path, "plan_eval", {15.0: [True, True]})
    metrics = tmp_path / "plan_eval/0/metrics.json"
    metrics.write_text(json.dumps({**json.loads(metrics.read_text()), "model_evaluations_per_decision": 1350.0}))
    lines = {line.split(" |")[0]: line for line in summary.render(tmp_path)[0].splitlines()}
    header = lines["| planner"].split(" | ")
    column = header.index("model evaluations per decision")
    assert lines["| default before retraining (fcn on the warm-up only)"].split(" | ")[column] == "1,350"
    assert lines["| paper (+experiment=paper: random shooting, n=30, h=3, linreg)"].split(" | ")[column] == "-"
