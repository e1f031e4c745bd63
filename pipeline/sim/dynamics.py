"""Friction-limited vehicle dynamics: a dynamic single-track model with saturating tyres and
rate-limited actuators, shared by every vehicle of the scenario.

Why not highway-env's `Vehicle.step`: it is a kinematic bicycle whose velocity direction jumps
with the steering angle and whose lateral acceleration is unbounded (escapes at 1.3 g). Here
lateral motion builds up through yaw rate and side slip, and no tyre force exceeds the friction
circle, so the vehicle's acceleration never exceeds `mu * g`.

The equations are those of CommonRoad's single-track drift model (`vehiclemodels`
`vehicle_dynamics_std`, Althoff & Wuersching 2020), with the BMW 320i parameters of
`parameters_vehicle2` and the same Pacejka lateral formula, except for the longitudinal tyre
force: instead of wheel-spin states (stiff, ~1 ms steps) the commanded force is applied
directly, split between the axles and clipped to each axle's friction limit (an ideal ABS /
traction control). Each axle's total force then satisfies |F| <= mu * F_z, and since the axle
loads sum to m * g, |a| <= mu * g for the whole vehicle. `benchmarks/vehicle_dynamics.py`
drives both models through standard manoeuvres to show that they agree.

State (CoG reference, like CommonRoad): position x, y [m], yaw psi [rad], speed v [m/s] of the
CoG, side-slip angle beta [rad] (velocity direction = psi + beta), yaw rate r [rad/s], front
wheel angle delta [rad], and the actuator outputs drive and brake [m/s^2].
Below `KINEMATIC_SPEED_MPS` (where the tyre equations become stiff) the model falls back to the
kinematic single track, whose lateral acceleration there is tiny.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

G_MPS2 = 9.81  # [m/s^2] gravity
DRY_ASPHALT_MU = 1.0  # [-] tyre-road friction coefficient, dry asphalt (textbook range 0.8-1.0)
WET_ASPHALT_MU = 0.6  # [-] wet asphalt (textbook range 0.5-0.7)

# BMW 320i, CommonRoad `parameters_vehicle2` (vehicle id 2); the tyre is its Pacejka set.
BMW_320I = dict(
    mass_kg=1093.2952334674046,
    yaw_inertia_kgm2=1791.5995300122856,  # I_z
    cog_to_front_m=1.1561957064,  # a
    cog_to_rear_m=1.4227170936,  # b
    cog_height_m=0.61373004,  # h_s, used for the longitudinal load transfer
    brake_front_share=0.66,  # T_sb: share of the braking force on the front axle
    wheel_inertia_kgm2=1.7,  # I_y_w, per axle (single track)
    wheel_radius_m=0.344,  # R_w
    drive_front_share=0.0,  # T_se: rear-wheel drive
    tyre_c=1.3507,  # p_cy1, Pacejka shape factor C (lateral)
    tyre_e=-0.0074722,  # p_ey1, Pacejka curvature factor E (lateral)
    tyre_stiffness_per_load=21.92,  # |p_ky1| [1/rad]: cornering stiffness / vertical load
    longitudinal_friction_ratio=1.1739 / 1.0489,  # p_dx1 / p_dy1: the tyre grips 12% more in braking
)

KINEMATIC_SPEED_MPS = 3.0  # [m/s] below this speed the kinematic single track is used
SUBSTEPS = 3  # integration substeps per simulator step (explicit midpoint, 16.7 ms at 20 Hz)


@dataclass(frozen=True)
class VehicleParams:
    """Chassis, tyre and actuator parameters of one vehicle (immutable, shared by copies)."""

    friction_coefficient: float  # [-] mu: peak tyre force / vertical load, every direction
    max_steering_rad: float  # [rad] front-wheel angle limit
    steering_rate_radps: float  # [rad/s] front-wheel angle rate limit
    max_accel_mps2: float  # [m/s^2] drive limit (full throttle)
    max_decel_mps2: float  # [m/s^2] brake limit (full pedal), before the tyres' limit
    throttle_build_up_s: float  # [s] time from no drive to full drive (and back)
    brake_build_up_s: float  # [s] time from the brake command to full braking force (and back)
    mass_kg: float = BMW_320I["mass_kg"]
    yaw_inertia_kgm2: float = BMW_320I["yaw_inertia_kgm2"]
    cog_to_front_m: float = BMW_320I["cog_to_front_m"]
    cog_to_rear_m: float = BMW_320I["cog_to_rear_m"]
    cog_height_m: float = BMW_320I["cog_height_m"]
    brake_front_share: float | None = None  # None: by axle load (ideal EBD); the BMW's fixed split is 0.66
    drive_front_share: float = BMW_320I["drive_front_share"]
    wheel_inertia_kgm2: float = BMW_320I["wheel_inertia_kgm2"]
    wheel_radius_m: float = BMW_320I["wheel_radius_m"]
    longitudinal_friction_ratio: float = 1.0  # mu_x / mu; 1 is a friction circle (|a| <= mu g)
    tyre_c: float = BMW_320I["tyre_c"]
    tyre_e: float = BMW_320I["tyre_e"]
    tyre_stiffness_per_load: float = BMW_320I["tyre_stiffness_per_load"]

    @property
    def wheelbase_m(self) -> float:
        return self.cog_to_front_m + self.cog_to_rear_m

    @property
    def translational_mass_share(self) -> float:
        """m / (m + wheels' equivalent mass): the part of a wheel torque that moves the car
        (the rest spins the two axles' wheels up or down)."""
        return self.mass_kg / (self.mass_kg + 2 * self.wheel_inertia_kgm2 / self.wheel_radius_m**2)

    @cached_property
    def integration_constants(self) -> tuple[float, ...]:
        """What `SingleTrack._integrate` reads every substep, computed once per parameter set:
        (lf, lr, m, I_z, wheelbase, h_s, translational mass share, mu, mu_x, Pacejka C, E, B)."""
        mu = self.friction_coefficient
        pacejka_b = -self.tyre_stiffness_per_load / (self.tyre_c * mu)
        return (
            self.cog_to_front_m, self.cog_to_rear_m, self.mass_kg, self.yaw_inertia_kgm2, self.wheelbase_m,
            self.cog_height_m, self.translational_mass_share, mu, mu * self.longitudinal_friction_ratio,
            self.tyre_c, self.tyre_e, pacejka_b,
        )  # fmt: skip

    def __deepcopy__(self, memo):  # immutable: env copies share it
        return self


def tyre_lateral_force_n(slip_rad: float, load_n: float, mu: float, c: float, e: float, k: float) -> float:
    """Pacejka magic formula, pure lateral slip, no camber (CommonRoad's `formula_lateral`).

    Peak |F| = mu * load (at ~0.15 rad slip on the BMW tyre), cornering stiffness k * load
    [N/rad] whatever mu (a wet road lowers the peak, not the stiffness, as Pacejka's lambda_mu
    scaling does). Sign convention: the force opposes the slip angle.
    """
    b = -k / (c * mu)
    bs = b * slip_rad
    return mu * load_n * math.sin(c * math.atan(bs - e * (bs - math.atan(bs))))


_PI, _TWO_PI = math.pi, 2 * math.pi


def _ramp(value: float, target: float, max_change: float) -> float:
    """`value` moved towards `target` by at most `max_change`."""
    if target > value + max_change:
        return value + max_change
    if target < value - max_change:
        return value - max_change
    return target


class SingleTrack:
    """One vehicle's dynamic state; `step` advances it by dt under commanded targets.

    Scalar `math` on purpose: four vehicles at 20 Hz, where numpy's per-call overhead would
    cost more than the arithmetic.
    """

    __slots__ = ("p", "x", "y", "psi", "v", "beta", "r", "delta", "drive", "brake", "_forces")

    def __init__(self, params: VehicleParams, x: float, y: float, psi: float, v: float) -> None:
        self.p = params
        self.x, self.y, self.psi, self.v = float(x), float(y), float(psi), float(v)
        self.beta = self.r = self.delta = 0.0
        self.drive = self.brake = 0.0  # [m/s^2] actuator outputs (drive >= 0, brake >= 0)
        self._forces: tuple = (math.nan, 0.0, ())  # the last command, its sign, its `_axle_forces`

    def __deepcopy__(self, memo: dict) -> "SingleTrack":
        """Every slot holds an immutable value (floats, a tuple of floats, the shared params)."""
        twin = SingleTrack.__new__(SingleTrack)
        for name in self.__slots__:
            setattr(twin, name, getattr(self, name))
        memo[id(self)] = twin
        return twin

    @property
    def velocity(self) -> tuple[float, float]:
        """(vx, vy) [m/s] of the CoG, including the side slip."""
        course = self.psi + self.beta
        return (self.v * math.cos(course), self.v * math.sin(course))

    def step(self, steering_target_rad: float, accel_target_mps2: float, dt: float) -> None:
        """Advance by `dt` [s] towards a front-wheel angle and a longitudinal acceleration.

        The actuators move towards their targets at their rate limits; the tyres then deliver
        what friction allows of the resulting forces.
        """
        p = self.p
        h = dt / SUBSTEPS
        steering_target = min(max(steering_target_rad, -p.max_steering_rad), p.max_steering_rad)
        drive_target = min(max(accel_target_mps2, 0.0), p.max_accel_mps2)
        brake_target = min(max(-accel_target_mps2, 0.0), p.max_decel_mps2)
        d_delta = p.steering_rate_radps * h
        d_drive = p.max_accel_mps2 / p.throttle_build_up_s * h if p.throttle_build_up_s > 0 else math.inf
        d_brake = p.max_decel_mps2 / p.brake_build_up_s * h if p.brake_build_up_s > 0 else math.inf
        for _ in range(SUBSTEPS):
            delta = _ramp(self.delta, steering_target, d_delta)
            drive = _ramp(self.drive, drive_target, d_drive)
            brake = _ramp(self.brake, brake_target, d_brake)
            # the actuators ramp during the substep: integrate with their mean values
            self._integrate(h, 0.5 * (self.delta + delta), 0.5 * (self.drive + drive - self.brake - brake))
            self.delta, self.drive, self.brake = delta, drive, brake

    def _integrate(self, h: float, delta: float, accel_cmd: float) -> None:
        """One step of length h [s] with wheel angle and command held: the kinematic model at
        low speed, else the dynamic one (its straight-running special case when nothing
        turns: most HDV steps)."""
        if self.v < KINEMATIC_SPEED_MPS:
            self._integrate_kinematic(h, delta, accel_cmd)
        elif delta == 0.0 and self.beta == 0.0 and self.r == 0.0:
            self._integrate_straight(h, accel_cmd)
        else:
            self._integrate_dynamic(h, delta, accel_cmd)

    def _axle_forces(self, accel_cmd: float) -> tuple[float, float, float, float]:
        """(Fx front, Fx rear, lateral peak front, lateral peak rear) [N] under a command.

        Loads include the longitudinal load transfer (from the command, as in CommonRoad
        STD); each axle's longitudinal force is clipped to mu_x * load and leaves a lateral
        peak of mu * load * sqrt(1 - (Fx / (mu_x * load))^2) (friction ellipse). They depend
        only on the command, so they are computed once per substep, and not again while the
        command stays the same (held pedals: most substeps).
        """
        last, last_sign, forces = self._forces
        sign = math.copysign(1.0, accel_cmd)  # -0.0 and 0.0 give forces of other signs of zero
        if accel_cmd == last and sign == last_sign:  # the pedals settled: the same command as the last substep
            return forces
        p = self.p
        lf, lr, m, _, wheelbase, cog_height, mass_share, mu, mu_x, *_ = p.integration_constants
        load_f = m * (G_MPS2 * lr - accel_cmd * cog_height) / wheelbase
        load_r = m * (G_MPS2 * lf + accel_cmd * cog_height) / wheelbase
        load_f = load_f if load_f > 0.0 else 0.0
        load_r = load_r if load_r > 0.0 else 0.0
        force = m * accel_cmd * mass_share
        if accel_cmd > 0:
            front_share = p.drive_front_share
        elif p.brake_front_share is None:
            front_share = load_f / (load_f + load_r)
        else:
            front_share = p.brake_front_share
        cap_f, cap_r = mu_x * load_f, mu_x * load_r
        fx_f = min(max(force * front_share, -cap_f), cap_f)
        fx_r = min(max(force * (1.0 - front_share), -cap_r), cap_r)
        used_f = fx_f / cap_f if cap_f > 0.0 else 1.0
        used_r = fx_r / cap_r if cap_r > 0.0 else 1.0
        peak_f = mu * load_f * math.sqrt(max(1.0 - used_f * used_f, 0.0))
        peak_r = mu * load_r * math.sqrt(max(1.0 - used_r * used_r, 0.0))
        self._forces = (accel_cmd, sign, (fx_f, fx_r, peak_f, peak_r))
        return fx_f, fx_r, peak_f, peak_r

    def _integrate_dynamic(self, h: float, delta: float, accel_cmd: float) -> None:
        """Explicit midpoint on CommonRoad STD's body equations: (dv/dt, dbeta/dt, dr/dt)
        evaluated at the start and at the midpoint. Lateral tyre forces are the Pacejka curve of
        each slip angle (`tyre_lateral_force_n`'s shape, inlined: this runs 3 times per vehicle
        per simulator step) with its peak lowered to what the axle's longitudinal force leaves.
        """
        lf, lr, m, yaw_inertia, *_, c, e, b = self.p.integration_constants
        fx_f, fx_r, peak_f, peak_r = self._axle_forces(accel_cmd)
        if accel_cmd < 0.0 and math.cos(self.beta) < 0.0:  # sliding backwards: brakes still oppose the motion
            fx_f, fx_r = -fx_f, -fx_r
        sin_d, cos_d = math.sin(delta), math.cos(delta)
        v0, beta0, r0 = self.v, self.beta, self.r
        v, beta, r = v0, beta0, r0
        for stage in (0, 1):  # the rates at the start, then at the midpoint
            sin_b, cos_b = math.sin(beta), math.cos(beta)
            vy, vx = v * sin_b, v * cos_b
            # slip angles by atan2, so that a spinning car (|beta| > 90 deg) keeps sensible forces
            bs = b * ((math.atan2(vy + lf * r, vx) - delta + _PI) % _TWO_PI - _PI)  # wrapped to [-pi, pi)
            fy_f = peak_f * math.sin(c * math.atan(bs - e * (bs - math.atan(bs))))
            bs = b * math.atan2(vy - lr * r, vx)
            fy_r = peak_r * math.sin(c * math.atan(bs - e * (bs - math.atan(bs))))
            sin_db = sin_d * cos_b - cos_d * sin_b  # sin(delta - beta)
            cos_db = cos_d * cos_b + sin_d * sin_b  # cos(delta - beta)
            dv = (-fy_f * sin_db + fy_r * sin_b + fx_r * cos_b + fx_f * cos_db) / m
            dr = (fy_f * cos_d * lf - fy_r * lr + fx_f * sin_d * lf) / yaw_inertia
            dbeta = -r + (fy_f * cos_db + fy_r * cos_b - fx_r * sin_b + fx_f * sin_db) / (m * v)
            if stage == 0:
                v = v0 + 0.5 * h * dv
                beta = beta0 + 0.5 * h * dbeta
                r = r0 + 0.5 * h * dr
        course_mid = self.psi + 0.5 * h * r0 + beta
        self.x += h * v * math.cos(course_mid)
        self.y += h * v * math.sin(course_mid)
        self.psi += h * r
        self.v = max(v0 + h * dv, 0.0)
        self.beta = beta0 + h * dbeta
        self.r = r0 + h * dr

    def _integrate_straight(self, h: float, accel_cmd: float) -> None:
        """`_integrate_dynamic` when the wheel, the side slip and the yaw rate are all zero:
        the slip angles are zero, so are the lateral forces, the yaw and side-slip rates; only
        the speed changes. The same x, y, psi and v to the bit (`tests/sim/test_dynamics.py`
        compares the two), at a fifth of the cost."""
        fx_f, fx_r, _, _ = self._axle_forces(accel_cmd)
        dv = (0.0 + fx_r + fx_f) / self.p.mass_kg
        v0 = self.v
        v_mid = v0 + 0.5 * h * dv
        self.x += h * v_mid * math.cos(self.psi)
        self.y += h * v_mid * math.sin(self.psi)
        self.v = max(v0 + h * dv, 0.0)
        self.beta = self.r = 0.0

    def _integrate_kinematic(self, h: float, delta: float, accel_cmd: float) -> None:
        """Kinematic single track at the CoG (CommonRoad `ks_cog`) for low speeds, where the
        tyre equations are too stiff for this step size.

        Its side slip is set by the steering geometry, which would turn the velocity vector
        instantly on entering this regime; the velocity change per substep is therefore
        clipped to mu * g * h like any other tyre force.
        """
        p = self.p
        limit = p.friction_coefficient * G_MPS2 * h  # [m/s] largest velocity change this substep
        beta_kin = math.atan(math.tan(delta) * p.cog_to_rear_m / p.wheelbase_m)
        speed = max(self.v + accel_cmd * p.translational_mass_share * h, 0.0)
        self.r = speed * math.cos(beta_kin) * math.tan(delta) / p.wheelbase_m
        psi = self.psi + self.r * h
        vx0, vy0 = self.velocity
        dvx = speed * math.cos(psi + beta_kin) - vx0
        dvy = speed * math.sin(psi + beta_kin) - vy0
        change = math.hypot(dvx, dvy)
        if change > limit:
            dvx, dvy = dvx * limit / change, dvy * limit / change
        vx, vy = vx0 + dvx, vy0 + dvy
        self.x += 0.5 * (vx0 + vx) * h
        self.y += 0.5 * (vy0 + vy) * h
        self.psi = psi
        self.v = math.hypot(vx, vy)
        self.beta = math.atan2(vy, vx) - psi if self.v > 0.0 else 0.0
