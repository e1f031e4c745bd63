"""benchmarks.env_speed: its results page holds both traffic settings under the header."""

import re

from benchmarks import env_speed
from tests.benchmarks.pages import published


def test_the_page_names_its_command_and_holds_one_row_a_traffic_setting(tmp_path, capsys):
    argv = ["--steps", "50", "--traffic", "2", "--page", "speed", "--results-dir", str(tmp_path)]
    env_speed.main(argv)
    page = published(tmp_path, "speed", "benchmarks.env_speed", argv)
    rows = re.findall(r"^\| (\d+) \| (\d+) \| [\d.]+ \| (\d+) \| [\d.]+ \| [\d.]+x \|$", page, re.M)
    assert [int(v) for v, *_ in rows] == [4, 6]
    assert all(int(ours) > 0 and int(stock) > 0 for _, ours, stock in rows)
    assert f"results page: {tmp_path / 'speed.md'}" in capsys.readouterr().out
