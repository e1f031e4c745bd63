"""Euro NCAP AEB Car-to-Car Rear braking (CCRb) grid: `ncap_ccrb`.

The protocol's test: the vehicle under test follows the target at the same speed (50 km/h) and a
fixed headway (12 or 40 m, front of the follower to the rear of the target), and the target
brakes to a stop at 2 or 6 m/s^2. The grid adds the project's speeds (54, 72, 90 km/h) and the
R157 amendment's 130 km/h to the protocol's 50 km/h. The protocol scores avoidance (and speed
reduction); it has no "must avoid" rule of the R157 kind: a cell is judged against the
reference driver.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from pipeline.sim.families.base import FixedScene, Scene
from pipeline.sim.families.grid import KPH, Axis, GridParams, follower_out_of_reach, out_of_reach_lead
from pipeline.sim.families.r157 import LEAD_IN_S, SETTLE_S, SIDE_LANE, _common_speeds, _positive_points, braking_lead
from pipeline.sim.families.registry import register_family

if TYPE_CHECKING:
    from highway_env.vehicle.kinematics import Vehicle


@dataclass
class NcapCcrbParams(GridParams):
    """CCRb: both at `speed_kph`, `headway_m` apart (free space), the target brakes at
    `target_decel_mps2` (delivered, up to what its tyres give) from `LEAD_IN_S` on, to a stop."""

    FAMILY: ClassVar[str] = "ncap_ccrb"
    AXES: ClassVar[tuple[str, ...]] = ("speed_kph", "headway_m", "target_decel_mps2")
    ID_PARTS: ClassVar[dict] = {"speed_kph": ("v", "kph"), "headway_m": ("gap", "m"), "target_decel_mps2": ("a", "mps2")}
    MAIN_AXES: ClassVar[tuple[str, str]] = ("target_decel_mps2", "headway_m")

    speed_kph: Any = field(default_factory=lambda: Axis(values=[50.0, 54.0, 72.0, 90.0, 130.0]))
    headway_m: Any = field(default_factory=lambda: Axis(values=[12.0, 40.0]))  # [m] front of the CAV to the rear of the target
    target_decel_mps2: Any = field(default_factory=lambda: Axis(values=[2.0, 6.0]))  # [m/s^2]

    def check_points(self, points) -> None:
        _positive_points(self, points, self.AXES)

    def scene(self, values, scenario) -> FixedScene:
        speed = values["speed_kph"] / KPH
        length = LEAD_IN_S + values["headway_m"] / speed + speed / values["target_decel_mps2"] + SETTLE_S
        return FixedScene(_common_speeds(speed, speed), follower_out_of_reach(speed, length), length)


def build(params: NcapCcrbParams, scene: Scene) -> dict[str, Vehicle]:
    values = params.selected().values
    target = braking_lead(scene, values["headway_m"], values["target_decel_mps2"])
    return {"at_fault": target, "lead": out_of_reach_lead(scene, SIDE_LANE["right"])}


register_family(NcapCcrbParams, build)
