"""benchmarks.vehicle_dynamics: its results page holds one row a manoeuvre and speed under the header."""

import re

import pytest

from tests.benchmarks.pages import published

pytest.importorskip("vehiclemodels")  # the dev extra: CommonRoad's reference models

from benchmarks import vehicle_dynamics  # noqa: E402


def test_the_page_names_its_command_and_holds_one_row_a_manoeuvre_and_speed(tmp_path, capsys):
    argv = ["--out", str(tmp_path / "vd.json"), "--page", "vd", "--results-dir", str(tmp_path)]
    vehicle_dynamics.main(argv)
    page = published(tmp_path, "vd", "benchmarks.vehicle_dynamics", argv)
    rows = re.findall(r"^\| (\w+) \| (\d+) \| [\d.]+ \| ([\d.]+) \| [\d.]+ \| [\d.]+ \| [+-][\d.]+% \| (met|MISSED) \|$", page, re.M)
    manoeuvres = vehicle_dynamics.MANOEUVRES
    assert [(r[0], int(r[1])) for r in rows] == [(m, int(v)) for m in manoeuvres for v in vehicle_dynamics.SPEEDS_MPS]
    met = sum(r[3] == "met" for r in rows)
    assert f"Targets met in {met} of {len(rows)} rows." in page
    assert all((float(r[2]) <= vehicle_dynamics.TARGET_ERROR_M) or r[3] == "MISSED" for r in rows)
    assert f"results page: {tmp_path / 'vd.md'}" in capsys.readouterr().out
