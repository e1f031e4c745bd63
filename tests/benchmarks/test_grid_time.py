"""benchmarks.grid_time: the cells whose outcome differs between two runs, and its refusals."""

import pandas as pd
import pytest

from benchmarks import grid_time


def _run(rows):
    return pd.DataFrame(rows, columns=["cell", "success", "collision", "steps"])


def test_differing_cells_names_every_cell_whose_outcome_moved():
    a = _run([("c1", True, "", 100), ("c2", False, "lead", 40), ("c3", True, "", 100)])
    assert grid_time.differing_cells(a, a.copy()) == []
    b = _run([("c1", True, "", 100), ("c2", False, "road_edge", 40), ("c3", True, "", 99)])
    assert grid_time.differing_cells(a, b) == ["c2", "c3"]
    assert grid_time.differing_cells(a, a.iloc[:2]) == ["c3"]  # a cell missing from one run


def test_a_missing_pair_or_a_single_process_is_refused_before_any_run(tmp_path):
    with pytest.raises(SystemExit, match="--pair .*no published pair"):
        grid_time.main(["--pair", str(tmp_path), "--results-dir", str(tmp_path)])
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(SystemExit, match="--jobs 1: at least 2"):
        grid_time.main(["--pair", str(tmp_path), "--jobs", "1", "--results-dir", str(tmp_path)])
    assert not list(tmp_path.glob("*.md"))
