"""UN R157's careful and competent (C&C) driver for all three of the regulation's disturbances.

`human_reference.CCDriverAgent` perceives one: a vehicle beside the CAV moving 0.375 m towards
its lane (a cut-in). The regulation's model (Annex 3; as esmini's `ControllerALKS_R157SM`
reference driver implements it) perceives two more, for a vehicle ahead in the CAV's lane:
- deceleration: the lead decelerates harder than `lead_decel_threshold_mps2` (5 m/s^2);
- cut-out: the lead moves `lateral_threshold_m` sideways out of the CAV's lane while another
  vehicle is ahead of it in that lane (what the cut-out reveals; the project's sensor sees
  through cars, so that vehicle is observed from the start).
Each trigger starts the same sequence: `perception_s` of risk perception, `reaction_s` of
reaction, then braking along the jerk-limited profile to `max_decel_g` (`ProfileBraking`).
The model's vehicle has AEB too (esmini's reference driver: `BRAKE_AEB`): with no delay, once a
vehicle ahead covers the CAV's front (lateral offset within `aeb_overlap_tolerance_m`) at a TTC
(free space over closing speed) below `aeb_ttc_s`, it brakes towards `aeb_decel_g` at
`aeb_jerk_mps3`; the deceleration asked for is the larger of the two profiles.
Lateral positions are tracked per vehicle id (`env.observed_ids`), so the rows' nearest-first
order may change from step to step. It never steers. Unlike esmini's driver it brakes after
every trigger (esmini's goes back to cruising if the TTC or time headway is above 2 s when its
reaction time has passed): the reference avoids at least what the regulation's would.
"""

from __future__ import annotations

import numpy as np

from pipeline.checks import NonNegativeFloat, PositiveFloat, checked
from pipeline.planning.human_reference import G_MPS2, CCDriverAgent
from pipeline.sim.features import ACCELERATION, POSITION, VELOCITY

VEHICLE_LENGTH_M = 5.0  # highway-env's Vehicle.LENGTH: the free space is the centre distance less one length


@checked
class R157CCDriverAgent(CCDriverAgent):
    """The careful and competent driver of UN R157 Annex 3: cut-in, cut-out and deceleration
    triggers (see the module docstring)."""

    def __init__(
        self,
        lateral_threshold_m: PositiveFloat,
        perception_s: NonNegativeFloat,
        reaction_s: NonNegativeFloat,
        max_decel_g: PositiveFloat,
        jerk_mps3: PositiveFloat,
        lane_width_m: PositiveFloat,
        lead_decel_threshold_mps2: PositiveFloat,
        aeb_ttc_s: PositiveFloat,
        aeb_decel_g: PositiveFloat,
        aeb_jerk_mps3: PositiveFloat,
        aeb_overlap_tolerance_m: PositiveFloat,
    ):
        super().__init__(lateral_threshold_m, perception_s, reaction_s, max_decel_g, jerk_mps3, lane_width_m)
        self.lead_decel_threshold = lead_decel_threshold_mps2
        self.aeb_ttc_s, self.aeb_decel_mps2, self.aeb_jerk = aeb_ttc_s, aeb_decel_g * G_MPS2, aeb_jerk_mps3
        self.aeb_tolerance = aeb_overlap_tolerance_m

    def reset(self, env, obs) -> None:
        super().reset(env, obs)
        self.first_y: dict[int, float] = {}
        self.cause: str | None = None
        self.aeb_at: float | None = None
        self._remember(env, obs)

    def _act(self, env, obs) -> int:
        if self.aeb_at is None and self.aeb_triggered(obs):
            self.aeb_at = self.t
        return super()._act(env, obs)

    def target_decel_mps2(self) -> float:
        aeb = 0.0 if self.aeb_at is None else min(self.aeb_decel_mps2, self.aeb_jerk * (self.t - self.aeb_at))
        return max(super().target_decel_mps2(), aeb)

    def aeb_triggered(self, obs) -> bool:
        """A vehicle ahead covers the CAV's front and its TTC is below `aeb_ttc_s`."""
        cav_x, cav_y = obs[0, POSITION]
        gap = obs[1:, POSITION.start] - cav_x - VEHICLE_LENGTH_M
        closing = obs[0, VELOCITY.start] - obs[1:, VELOCITY.start]
        covers = np.abs(obs[1:, POSITION.start + 1] - cav_y) <= self.aeb_tolerance
        with np.errstate(divide="ignore", invalid="ignore"):
            ttc = np.where(closing > 0, gap / closing, np.inf)
        return bool(np.any(covers & (gap > -VEHICLE_LENGTH_M) & (ttc < self.aeb_ttc_s)))

    def _remember(self, env, obs) -> None:
        for vehicle_id, y in zip(env.observed_ids[1:], obs[1:, POSITION.start + 1]):
            self.first_y.setdefault(int(vehicle_id), float(y))

    def triggered(self, env, obs) -> bool:
        self._remember(env, obs)
        cav_x, cav_y = obs[0, POSITION]
        x, y = obs[1:, POSITION.start], obs[1:, POSITION.start + 1]
        start = np.array([self.first_y[int(i)] for i in env.observed_ids[1:]])
        half_lane = self.lane_width / 2
        ahead = x > cav_x
        in_lane = np.abs(y - cav_y) < half_lane
        started_in_lane = np.abs(start - cav_y) < half_lane
        towards = (y - start) * np.sign(cav_y - start)  # 0 for a vehicle that started in the lane
        beside = ~started_in_lane & (np.abs(start - cav_y) <= 1.5 * self.lane_width)
        causes = {
            "cut_in": bool(np.any(beside & (towards >= self.threshold))),
            "deceleration": bool(np.any(ahead & in_lane & (-obs[1:, ACCELERATION.start] >= self.lead_decel_threshold))),
            "cut_out": bool(
                np.any(ahead & started_in_lane & (np.abs(y - start) >= self.threshold))
                and np.any(ahead & in_lane & (np.abs(y - start) < self.threshold))
            ),
        }
        self.cause = next((name for name, hit in causes.items() if hit), None)
        return self.cause is not None
