"""benchmarks.planner_latency: its results page holds every cell it measured, under the header."""

import re
import sys

from benchmarks import planner_latency
from tests.benchmarks.pages import published


def test_the_page_names_its_command_and_holds_one_row_a_cell(trained_once, tmp_path, monkeypatch, capsys):
    models = trained_once / "outputs" / "models" / "linreg"
    argv = ["--models", str(models), "--decisions", "2", "--loop-decisions", "1", "--page", "latency", "--results-dir", str(tmp_path)]
    monkeypatch.setattr(sys, "argv", ["planner_latency", *argv])
    planner_latency.main()
    page = published(tmp_path, "latency", "benchmarks.planner_latency", argv)
    rows = re.findall(r"^\| (\d+) \| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| (\d+)x \|$", page, re.M)
    assert [(int(n), int(h)) for n, h, *_ in rows] == [(n, h) for n in planner_latency.NS for h in planner_latency.HS]
    printed = capsys.readouterr().out
    assert f"results page: {tmp_path / 'latency.md'}" in printed
