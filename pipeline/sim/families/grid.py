"""Deterministic parameter grids: families whose episodes are the cells of a grid.

A regulation's test catalogue is a grid, not a distribution: UN R157's ALKS tests and Euro
NCAP's AEB Car-to-Car tests vary a few parameters over fixed values, and a system is judged cell
by cell. A grid family's parameter class (`GridParams`) holds its axes as config, each a range
`[low, high, step]` plus extra `values` (`Axis`), and `cell`, the id of the cell an episode runs.
A cell id is built from the cell's values (`v60kph_dv-20kph_gap20m_vy1.75mps_left`): the same
values always give the same id, whatever else the grid holds, so an id stays valid when a grid is
refined. `scenario.<family>.cell=<id>` runs one cell; without a cell, plan_eval runs every cell
once (`pipeline.evaluation`), and the env refuses to reset.

A cell fixes the whole scene (`FixedScene`): each role's speed (no noise), no following traffic
within reach, and the episode's length; nothing is drawn, so a cell is the same episode for any
seed (for a deterministic planner). The families: `r157.py`, `ncap.py`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Optional

from pipeline.errors import ConfigError
from pipeline.sim.families.base import FamilyParams, FixedScene
from pipeline.sim.families.registry import GRID

FOLLOWER_MARGIN_M = 200.0  # [m] how far from the CAV the follower stays at the least


def follower_out_of_reach(speed_mps: float, duration_s: float) -> dict[str, float]:
    """The env's follower in a grid cell (`config.FOLLOWER_KEYS`, fixed: a cell draws nothing):
    further behind than it can drive in the cell's episode, plus `FOLLOWER_MARGIN_M`, so it never
    comes nearer than that even when the CAV stops at once (the regulation's tests have no
    following traffic); it drives as the midpoints of the default ranges."""
    return {
        "follower_behind_m": speed_mps * duration_s + FOLLOWER_MARGIN_M,
        "reaction_delay_s": 0.8,
        "follower_time_headway_s": 0.65,
        "follower_min_gap_m": 2.0,
    }

OUT_OF_REACH_AHEAD_M = 400.0  # [m] a role a test does not use drives this far ahead...
OUT_OF_REACH_FASTER_MPS = 10.0  # [m/s] ...this much faster than the CAV, in a lane the test leaves free


@dataclass
class Axis:
    """One numeric axis of a grid: the points of `range` ([low, high, step]: low, low + step, ...
    up to high) together with `values`, sorted, each once."""

    range: Optional[list] = None  # [low, high, step]
    values: list = field(default_factory=list)

    def points(self, key: str) -> tuple[float, ...]:
        """The axis' values; a malformed axis raises ConfigError naming `key`."""
        points: list[float] = []
        if self.range is not None:
            if not isinstance(self.range, (list, tuple)) or len(self.range) != 3 or not all(_number(v) for v in self.range):
                raise ConfigError(f"{key}.range must be [low, high, step] (three finite numbers), got {self.range!r}")
            low, high, step = (float(v) for v in self.range)
            if step <= 0 or high < low:
                raise ConfigError(f"{key}.range must have low <= high and a positive step, got {list(self.range)!r}")
            count = int(math.floor((high - low) / step + 1e-9))
            points += [low + i * step for i in range(count + 1)]
        if not isinstance(self.values, (list, tuple)) or not all(_number(v) for v in self.values):
            raise ConfigError(f"{key}.values must be a list of finite numbers, got {self.values!r}")
        points += [float(v) for v in self.values]
        if not points:
            raise ConfigError(f"{key} is an empty axis: give a range [low, high, step] or values")
        return tuple(sorted({round(p, 9) for p in points}))


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def axis_of(value, key: str) -> Axis:
    """`value` as an Axis: an Axis, or a mapping with its keys (from YAML or the env's dict)."""
    if isinstance(value, Axis):
        return value
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - {"range", "values"})
        if unknown:
            raise ConfigError(f"{key}: unknown axis key(s) {unknown}; an axis has `range` [low, high, step] and `values`")
        return Axis(range=value.get("range"), values=list(value.get("values") or []))
    raise ConfigError(f"{key} must be a grid axis {{range: [low, high, step], values: [...]}}, got {value!r}")


def format_value(value: float) -> str:
    """A number as it appears in a cell id: `60`, `-20`, `1.75`, `7.2`."""
    return f"{round(float(value), 6):g}"


@dataclass(frozen=True)
class Cell:
    """One cell of a grid: its id and the value of each axis (numbers; a side is a string)."""

    id: str
    values: Mapping[str, Any]


@dataclass
class GridParams(FamilyParams):
    """Base of a grid family's parameters: its axes (fields named in `AXES`: an `Axis`, or a list
    of strings for a categorical axis named in `CHOICES`) and the selected `cell`.

    A subclass sets `AXES` (cell-id order), `ID_PARTS` (axis -> id prefix, unit), `MAIN_AXES`
    (the two a report's pass/fail matrix spans: rows, columns), and implements `valid` (the
    catalogue's constraints between axes), `scene` (a cell's FixedScene) and `must_avoid`."""

    KIND: ClassVar[str] = GRID
    AXES: ClassVar[tuple[str, ...]] = ()
    ID_PARTS: ClassVar[dict[str, tuple[str, str]]] = {}
    CHOICES: ClassVar[dict[str, tuple[str, ...]]] = {}
    MAIN_AXES: ClassVar[tuple[str, str]] = ("", "")

    cell: Optional[str] = None  # the cell an episode runs (its id); None: plan_eval runs every cell

    def __post_init__(self) -> None:
        for name in self.AXES:
            if name in self.CHOICES:
                value = getattr(self, name)
                if not isinstance(value, (list, tuple)) or not value or any(v not in self.CHOICES[name] for v in value):
                    raise ConfigError(f"{self.key(name)} must be a non-empty list of {list(self.CHOICES[name])}, got {value!r}")
            else:
                setattr(self, name, axis_of(getattr(self, name), self.key(name)))
        points = {name: self.points(name) for name in self.AXES}
        self.check_points(points)
        cells = [Cell(self.cell_id(values), values) for values in _product(points) if self.valid(values)]
        if not cells:
            raise ConfigError(f"scenario.{self.FAMILY}: the grid has no valid cell (its axes: {points})")
        self._cells = {c.id: c for c in cells}
        if self.cell is not None and self.cell not in self._cells:
            near = difflib.get_close_matches(str(self.cell), list(self._cells), n=1, cutoff=0.0)
            raise ConfigError(
                f"{self.key('cell')}: no cell {self.cell!r} in the grid ({len(self._cells)} cells); did you mean {near[0]!r}?"
            )

    def points(self, name: str) -> tuple:
        value = getattr(self, name)
        return tuple(value) if name in self.CHOICES else value.points(self.key(name))

    def check_points(self, points: Mapping[str, tuple]) -> None:
        """Range checks of the axes' values (raise ConfigError naming the key)."""

    def valid(self, values: Mapping[str, Any]) -> bool:
        """Whether a combination of axis values is a test of the catalogue (its constraints)."""
        return True

    def cell_id(self, values: Mapping[str, Any]) -> str:
        parts = []
        for name in self.AXES:
            prefix, unit = self.ID_PARTS.get(name, ("", ""))
            value = values[name]
            parts.append(f"{prefix}{value if isinstance(value, str) else format_value(value)}{unit}")
        return "_".join(parts)

    def cells(self) -> tuple[Cell, ...]:
        """Every cell of the grid, in axis order (the first axis slowest)."""
        return tuple(self._cells.values())

    def cell_ids(self) -> tuple[str, ...]:
        """The cells an evaluation runs: the selected one, else all."""
        return (self.cell,) if self.cell is not None else tuple(self._cells)

    def cell_of(self, cell_id: str) -> Cell:
        """The cell called `cell_id` (KeyError if the grid has none)."""
        return self._cells[cell_id]

    def selected(self) -> Cell:
        if self.cell is None:
            raise ConfigError(
                f"{self.key('cell')}: a grid family's episode is one of its cells: set one "
                f"(e.g. {next(iter(self._cells))!r}), or run the whole grid with plan_eval"
            )
        return self._cells[self.cell]

    def drawn(self, rng) -> "GridParams":
        """A cell draws nothing: the selected cell, checked."""
        self.selected()
        return self

    def nominal(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def flat(self) -> dict[str, Any]:
        cell = self.selected()
        return {f"{self.FAMILY}.cell": cell.id, **{f"{self.FAMILY}.{k}": v for k, v in cell.values.items()}}

    def fixed_scene(self, scenario) -> FixedScene:
        return self.scene(self.selected().values, scenario)

    def scene(self, values: Mapping[str, Any], scenario) -> FixedScene:
        raise NotImplementedError

    def must_avoid(self, values: Mapping[str, Any], scenario) -> bool | None:
        """Whether the regulation says a collision in this cell is never acceptable; None when
        the catalogue gives no such rule (the cell is judged against the reference driver only)."""
        return None


def _product(points: Mapping[str, tuple]) -> list[dict[str, Any]]:
    combos: list[dict[str, Any]] = [{}]
    for name, values in points.items():
        combos = [{**c, name: v} for c in combos for v in values]
    return combos


def out_of_reach_lead(scene, lane: int):
    """Role `lead` for a test that has no second vehicle: an IDM driver `OUT_OF_REACH_AHEAD_M`
    ahead in `lane`, `OUT_OF_REACH_FASTER_MPS` faster than the CAV (beyond the sensor's range
    and never reached)."""
    from pipeline.sim.vehicles import LeadVehicle  # highway-env: only when a scene is built

    speed = scene.speeds["cav"] + OUT_OF_REACH_FASTER_MPS
    return LeadVehicle(scene.road, [OUT_OF_REACH_AHEAD_M, scene.lane_y_m(lane)], 0.0, speed, params=scene.vehicle_params)


def lane_change_duration_s(lateral_speed_mps: float, lane_width_m: float) -> float:
    """[s] the cosine lane change (`AtFaultVehicle`) of one lane width whose peak lateral speed is
    `lateral_speed_mps` (the catalogue's sinusoidal lane change at its maximum lateral velocity):
    peak = pi / 2 * width / duration."""
    return math.pi * lane_width_m / (2.0 * lateral_speed_mps)


def delivered_brake_command_mps2(decel_mps2: float, params) -> float:
    """The brake command whose steady delivery is `decel_mps2` (part of a brake torque spins the
    wheels down: `VehicleParams.translational_mass_share`); the tyres still cap it at mu g."""
    return decel_mps2 / params.translational_mass_share


KPH = 3.6  # [km/h per m/s]
