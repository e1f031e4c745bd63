"""Criticality measures of an episode: time headway (THW), time to collision (TTC), time to brake
(TTB), time to steer (TTS), post-encroachment time (PET) and the deceleration rate to avoid a
crash (DRAC), with the definitions of CommonRoad's criticality toolbox (CommonRoad-CriMe,
`commonroad_crime/measure/...`; it cannot be installed beside MLflow 3, so they are written here).

The road is straight along x with lanes by y, so CriMe's curvilinear (lanelet) coordinates are
x and lane index round(y / lane width). Each measure is taken from the CAV (row 0) to every HDV
at every recorded step; an episode keeps the minimum (the maximum for DRAC).

- THW (`time/thw.py`): for a vehicle ahead in the CAV's lane, the time until the CAV's front,
  along its recorded future, first passes where that vehicle's rear is now; inf if already
  past or never within the episode.
- TTC (`time/ttc.py`, Jansson's eq. 5.26): the headway HW (the CAV's front to the other's rear
  along the lane; inf if negative) with constant relative speed dv = v_o - v_e and relative
  acceleration da = a_o - a_e along the lane: -HW / dv when dv < 0 and |da| <= 0.1 m/s^2, else
  the first root of HW + dv t + da t^2 / 2 = 0 (inf if none). Not rounded to 0.01 s as CriMe does.
- DRAC (`acceleration/a_long_req.py`, constant acceleration: a_long_req = min(a_o - dv^2 / (2 HW),
  0), the "DRAC" of its documentation): the deceleration max(0, dv^2 / (2 HW) - a_o) the CAV
  needs to match the other's speed at its rear, for a vehicle ahead in its lane that it closes on
  (CriMe computes it for receding vehicles too; here it is 0 for them).
- TTB and TTS (`time/ttm.py`, `ttb.py`, `tts.py`: time to manoeuvre): the latest start, from now,
  of a manoeuvre that still avoids the collision predicted, found by CriMe's binary search over
  the start step; -inf if starting at once does not avoid it, inf if no collision is predicted.
  The prediction: the CAV at its current velocity (run-time: its own future is unknown), every
  HDV along its recorded future (CriMe predicts with the recorded trajectories), footprints of
  5 m x 2 m along the velocities, a collision being an overlap now or within the next step as the
  simulator decides (`pipeline.planning.collision`), within `HORIZON_S` (the truth: the sensor's
  range plays no part). Collisions in which an HDV comes from behind
  the CAV's rear bumper are not counted: the recorded drivers behind would have reacted to a
  CAV that braked. The manoeuvres are the project's own car (`pipeline.sim.dynamics`), from the
  current speed, brake and wheel (its actuators ramp from there): full braking (the full brake
  command, then what the tyres give) for TTB; a swerve to full lock, held, left or right (the
  later of the two) for TTS, checked against the vehicles only, as CriMe's TTS is (a held full
  lock leaves the road within about a second at highway speed).
- PET (`time/pet.py`): t_entry(A2, CA) - t_exit(A1, CA), A1 the vehicle that leaves the conflict
  area first. CriMe takes the conflict area from the lanelets of an intersection (on a straight
  road it is always inf); here every `PET_CELL_M` square of road that both footprints cover
  during the episode is a conflict area, and the episode's PET is the least over them (0 when
  both were in one at once, i.e. when they touched).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from pipeline.planning.collision import rectangles_overlap

LENGTH_M, WIDTH_M = 5.0, 2.0  # the footprint of every vehicle (highway-env's Vehicle.LENGTH, WIDTH)
HORIZON_S = 5.0  # [s] how far TTB and TTS look for a predicted collision
PET_CELL_M = 0.5  # [m] side of the squares a conflict area is made of
CONSTANT_ACCEL_TOLERANCE_MPS2 = 0.1  # CriMe's TTC: |da| at or below this is constant velocity

Profile = Callable[[float, int, tuple[float, float]], np.ndarray]
"""A manoeuvre: (speed [m/s], steps, actuators) -> (steps, 3) array of (forward [m], lateral
[m], heading change [rad]) after 1, 2, ... steps of it, from the origin heading +x at that speed
(lateral and heading in the road's convention: +y to the right); `actuators` is the CAV's
(brake [m/s^2], front-wheel angle [rad]) when it starts, which its actuators ramp from."""

MEASURES = ("thw_min_s", "ttc_min_s", "ttb_min_s", "tts_min_s", "pet_min_s", "drac_max_mps2")
"""An episode's summary, in this order: minima, and DRAC's maximum."""


def headway_m(ego_x: float, other_x: float, length_m: float = LENGTH_M) -> float:
    """[m] HW: from the CAV's front to the other's rear along the road; inf if it is not ahead."""
    gap = (other_x - length_m / 2) - (ego_x + length_m / 2)
    return gap if gap >= 0 else math.inf


def ttc_s(gap_m: float, v_ego: float, v_other: float, a_ego: float = 0.0, a_other: float = 0.0) -> float:
    """[s] CriMe's TTC of a vehicle `gap_m` (HW) ahead, speeds and accelerations along the lane."""
    if not math.isfinite(gap_m):
        return math.inf
    dv, da = v_other - v_ego, a_other - a_ego
    if dv < 0 and abs(da) <= CONSTANT_ACCEL_TOLERANCE_MPS2:
        return -gap_m / dv
    discriminant = dv * dv - 2.0 * gap_m * da
    if discriminant < 0:
        return math.inf
    if (dv < 0 and da != 0) or (dv >= 0 > da):
        return -dv / da - math.sqrt(discriminant) / da
    return math.inf


def drac_mps2(gap_m: float, v_ego: float, v_other: float, a_other: float = 0.0) -> float:
    """[m/s^2] DRAC (CriMe's constant-acceleration a_long_req, as a positive deceleration) of a
    vehicle `gap_m` (HW) ahead: 0 unless the CAV closes on it."""
    dv = v_other - v_ego
    if not math.isfinite(gap_m) or dv >= 0:
        return 0.0
    if gap_m <= 0:
        return math.inf
    return max(0.0, dv * dv / (2.0 * gap_m) - a_other)


def time_headway_s(ego_front_future_m: np.ndarray, other_rear_m: float, ego_front_m: float, dt_s: float) -> float:
    """[s] CriMe's THW: steps until the CAV's front (`ego_front_future_m`: after 1, 2, ... steps)
    first passes `other_rear_m`, times dt; inf if it is past already or never gets there."""
    if ego_front_m > other_rear_m:
        return math.inf
    passed = np.flatnonzero(np.asarray(ego_front_future_m) > other_rear_m)
    return (int(passed[0]) + 1) * dt_s if len(passed) else math.inf


def _units(heading: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(heading), np.sin(heading)], axis=-1)


def _hits(ego_pos, ego_vel, others_pos, others_vel, dt_s: float, length_m: float, width_m: float) -> np.ndarray:
    """(K,) bool: at each step, the CAV's footprint (ego_pos, ego_vel: (K, 2)) overlaps, now or
    within the next `dt_s` at constant velocity (the simulator's collision rule,
    `pipeline.planning.collision`), an HDV's (others_*: (K, M, 2)) that is not behind the CAV's
    rear bumper. Footprints point along the velocity."""
    offset = others_pos - ego_pos[:, None]
    reach = np.hypot(length_m, width_m) + dt_s * np.hypot(*(others_vel - ego_vel[:, None]).transpose(2, 0, 1))
    near = np.hypot(offset[..., 0], offset[..., 1]) <= reach  # farther apart, two footprints cannot meet within dt
    hits = np.zeros(len(ego_pos), dtype=bool)
    if not near.any():
        return hits
    k, m = np.nonzero(near)
    overlap = rectangles_overlap(ego_pos[k], ego_vel[k], others_pos[k, m], others_vel[k, m], length_m, width_m, dt_s)
    ahead = np.einsum("ni,ni->n", offset[k, m], _units(np.arctan2(ego_vel[k, 1], ego_vel[k, 0]))) >= -length_m / 2
    hits[k[overlap & ahead]] = True
    return hits


def _velocities(pos: np.ndarray, dt_s: float) -> np.ndarray:
    """(K, 2) velocities along a path (K, 2): each step's displacement to the next over dt, so
    that the collision test sweeps each footprint to where it is next (the last step keeps the
    one before's)."""
    ahead = np.diff(pos, axis=0) / dt_s
    return np.concatenate([ahead, ahead[-1:]]) if len(ahead) else np.zeros_like(pos)


def _path(pos0, dir0, speed, delay: int, steps: int, profile_steps: np.ndarray, dt_s: float):
    """The CAV's predicted positions and headings (steps, 2) after 1..steps steps: cruising at
    `speed` along `dir0` for `delay` steps, then the manoeuvre (`profile_steps`: (steps, 3),
    at least steps - delay rows)."""
    k = np.arange(1, steps + 1)
    forward = speed * dt_s * np.minimum(k, delay)
    lateral = np.zeros(steps)
    turn = np.zeros(steps)
    after = k > delay
    m = k[after] - delay - 1
    forward[after] += profile_steps[m, 0]
    lateral[after] = profile_steps[m, 1]
    turn[after] = profile_steps[m, 2]
    normal = np.array([-dir0[1], dir0[0]])
    pos = pos0 + forward[:, None] * dir0 + lateral[:, None] * normal
    base = math.atan2(dir0[1], dir0[0])
    return pos, _units(base + turn)


def time_to_manoeuvre_s(
    ego_pos: np.ndarray,
    ego_vel: np.ndarray,
    others_pos: np.ndarray,
    others_vel: np.ndarray,
    profiles: list[Profile],
    dt_s: float,
    length_m: float = LENGTH_M,
    width_m: float = WIDTH_M,
    hints: dict | None = None,
    actuators: tuple[float, float] = (0.0, 0.0),
) -> float:
    """[s] CriMe's time to manoeuvre from one step: the latest start (0, dt, 2 dt, ...) of any of
    `profiles` that keeps the CAV clear of the HDVs; inf if cruising on never collides, -inf if
    starting at once collides. `ego_pos`, `ego_vel`: (2,) now; `others_pos`, `others_vel`
    (K, M, 2): the HDVs after 1..K steps. Binary search over the start, as CriMe's
    `TTM.binary_search` (it assumes a later start never helps). `hints` (a dict kept from one
    step to the next) lets each search start from the previous step's answer; `actuators`: the
    CAV's (brake, wheel angle) now, where a manoeuvre starts from."""
    steps = len(others_pos)
    speed = float(np.hypot(*ego_vel))
    if steps == 0 or speed < 0.1:
        return math.inf
    dir0 = np.asarray(ego_vel, dtype=float) / speed
    cruise = ego_pos + speed * dt_s * np.arange(1, steps + 1)[:, None] * dir0
    hit = np.flatnonzero(_hits(cruise, np.broadcast_to(speed * dir0, cruise.shape), others_pos, others_vel, dt_s, length_m, width_m))
    if len(hit) == 0:
        return math.inf
    first_hit = int(hit[0]) + 1  # steps ahead of the predicted collision
    best = -math.inf
    for i, profile in enumerate(profiles):
        table = profile(speed, steps, actuators)

        def clear(delay: int) -> bool:
            pos, _ = _path(ego_pos, dir0, speed, delay, steps, table, dt_s)
            vel = _velocities(pos, dt_s)
            return not _hits(pos, vel, others_pos, others_vel, dt_s, length_m, width_m).any()

        latest = _latest_clear_start(clear, first_hit, None if hints is None else hints.get(i))
        if hints is not None:
            hints[i] = latest - 1  # a step later, the same start is one step nearer
        if latest >= 0:
            best = max(best, latest * dt_s)
    return best


def _latest_clear_start(clear: Callable[[int], bool], first_hit: int, guess: int | None) -> int:
    """The binary search's answer: the last start before the first colliding one (-1 if
    starting at once collides), given that a start at `first_hit` collides. A `guess` (the
    previous step's answer, one step on) is tried first: when `clear(guess)` and not
    `clear(guess + 1)`, it is the answer the search would find, in two tests instead of ~7."""
    if guess is not None and 0 <= guess < first_hit:
        if clear(guess) and not clear(guess + 1):
            return guess
    low, high = 0, first_hit
    while low < high:
        mid = (low + high) // 2
        if clear(mid):
            low = mid + 1
        else:
            high = mid
    return low - 1


def occupancy(pos: np.ndarray, heading: np.ndarray, cell_m: float = PET_CELL_M, length_m: float = LENGTH_M,
              width_m: float = WIDTH_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The squares a footprint (pos (T, 2), heading (T,)) covers (their centre inside it):
    (cells (N, 2) int, sorted; first step (N,), last step (N,) each covers it)."""
    pos, heading = np.asarray(pos, dtype=float), np.asarray(heading, dtype=float)
    c, s = np.cos(heading), np.sin(heading)
    half_x = 0.5 * (length_m * np.abs(c) + width_m * np.abs(s))
    half_y = 0.5 * (length_m * np.abs(s) + width_m * np.abs(c))
    low_x, low_y = np.floor((pos[:, 0] - half_x) / cell_m), np.floor((pos[:, 1] - half_y) / cell_m)
    span = int(math.ceil(math.hypot(length_m, width_m) / cell_m)) + 2  # squares a bounding box can reach across
    k = np.arange(span)
    gx = (low_x[:, None, None] + k[None, :, None]).astype(np.int64)  # (T, span, 1): candidate squares of each step
    gy = (low_y[:, None, None] + k[None, None, :]).astype(np.int64)  # (T, 1, span)
    cx = (gx + 0.5) * cell_m - pos[:, 0, None, None]
    cy = (gy + 0.5) * cell_m - pos[:, 1, None, None]
    cs, sn = c[:, None, None], s[:, None, None]
    inside = (np.abs(cx * cs + cy * sn) < length_m / 2) & (np.abs(-cx * sn + cy * cs) < width_m / 2)
    t, i, j = np.nonzero(inside)
    cells = np.stack([gx[t, i, 0], gy[t, 0, j]], axis=1)
    if not len(cells):
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    unique, inverse = np.unique(cells, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    first = np.full(len(unique), len(pos), dtype=np.int64)
    last = np.full(len(unique), -1, dtype=np.int64)
    np.minimum.at(first, inverse, t)
    np.maximum.at(last, inverse, t)
    return unique, first, last


def post_encroachment_time_s(a: tuple, b: tuple, dt_s: float) -> float:
    """[s] PET of two occupancies (`occupancy`): the least over shared squares of t_entry of the
    later vehicle minus t_exit (the first step after its last) of the earlier; 0 if both covered a
    square at overlapping steps; inf if they share none."""
    (cells_a, a_in, a_out), (cells_b, b_in, b_out) = a, b
    if not len(cells_a) or not len(cells_b):
        return math.inf
    key_a = cells_a[:, 0] * (1 << 32) + cells_a[:, 1]  # unique and sorted like the cells (|y| squares < 2^31)
    key_b = cells_b[:, 0] * (1 << 32) + cells_b[:, 1]
    _, ia, ib = np.intersect1d(key_a, key_b, assume_unique=True, return_indices=True)
    if not len(ia):
        return math.inf
    a_in, a_out, b_in, b_out = a_in[ia], a_out[ia], b_in[ib], b_out[ib]
    if np.any((a_out >= b_in) & (b_out >= a_in)):
        return 0.0
    gaps = np.where(a_out < b_in, b_in - (a_out + 1), a_in - (b_out + 1))
    return float(gaps.min() * dt_s)


def episode_criticality(
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
    heading: np.ndarray,
    dt_s: float,
    lane_width_m: float,
    brake: Profile,
    swerves: list[Profile],
    horizon_s: float = HORIZON_S,
    actuators: np.ndarray | None = None,
) -> dict[str, float]:
    """An episode's `MEASURES` from its truth: pos, vel, acc (T, V, 2) and heading (T, V), the CAV
    in vehicle column 0; `actuators` (T, 2): the CAV's brake [m/s^2] and wheel angle [rad] (zero
    if not given). TTB and TTS skip the HDVs too far away to be reached within the horizon."""
    if actuators is None:
        actuators = np.zeros((len(heading), 2))
    steps, vehicles = heading.shape
    lanes = np.rint(pos[..., 1] / lane_width_m).astype(int)
    thw = ttc = ttb = tts = math.inf
    drac = 0.0
    horizon = int(round(horizon_s / dt_s))
    brake_hints: dict = {}
    swerve_hints: dict = {}
    for t in range(steps):
        ex, evx, eax = pos[t, 0, 0], vel[t, 0, 0], acc[t, 0, 0]
        for j in range(1, vehicles):
            if lanes[t, j] != lanes[t, 0]:
                continue
            gap = headway_m(ex, pos[t, j, 0])
            if not math.isfinite(gap):
                continue
            thw = min(thw, time_headway_s(pos[t + 1:, 0, 0] + LENGTH_M / 2, pos[t, j, 0] - LENGTH_M / 2, ex + LENGTH_M / 2, dt_s))
            ttc = min(ttc, ttc_s(gap, evx, vel[t, j, 0], eax, acc[t, j, 0]))
            drac = max(drac, drac_mps2(gap, evx, vel[t, j, 0], acc[t, j, 0]))
        future = slice(t + 1, min(t + 1 + horizon, steps))
        speeds = np.hypot(*vel[t].T)
        reach = horizon_s * (speeds[0] + speeds[1:]) + 2 * LENGTH_M  # farther, no collision within the horizon is possible
        near = 1 + np.flatnonzero(np.hypot(*(pos[t, 1:] - pos[t, 0]).T) <= reach)
        if len(near) and (ttb > -math.inf or tts > -math.inf):  # once -inf, the episode's minimum is known
            others_pos, others_vel = pos[future][:, near], vel[future][:, near]
            if ttb > -math.inf:
                ttb = min(ttb, time_to_manoeuvre_s(pos[t, 0], vel[t, 0], others_pos, others_vel, [brake], dt_s,
                                                   hints=brake_hints, actuators=tuple(actuators[t])))  # fmt: skip
            if tts > -math.inf:
                tts = min(tts, time_to_manoeuvre_s(pos[t, 0], vel[t, 0], others_pos, others_vel, swerves, dt_s,
                                                   hints=swerve_hints, actuators=tuple(actuators[t])))  # fmt: skip
    ego = occupancy(pos[:, 0], heading[:, 0])
    pet = min((post_encroachment_time_s(ego, occupancy(pos[:, j], heading[:, j]), dt_s) for j in range(1, vehicles)), default=math.inf)
    return dict(zip(MEASURES, (thw, ttc, ttb, tts, pet, drac)))


class PhysicsManoeuvres:
    """TTB's and TTS's manoeuvres on the project's car (`pipeline.sim.dynamics.SingleTrack`),
    stepped at `dt_s` from a speed and the CAV's brake and wheel (its actuators ramp from
    there): full braking with the wheel straightened, and a full-lock swerve each way with the
    brake released. Profiles are computed once per start rounded to `SPEED_STEP_MPS`,
    `BRAKE_STEP_MPS2` and `WHEEL_STEP_RAD` (a grid asks for a few hundred), a left swerve being
    the mirror of a right one."""

    SPEED_STEP_MPS, BRAKE_STEP_MPS2, WHEEL_STEP_RAD = 0.1, 0.25, 0.005

    def __init__(self, params, dt_s: float, max_steps: int):
        self.params, self.dt_s, self.max_steps = params, dt_s, max_steps
        self._cache: dict[tuple, np.ndarray] = {}

    def _run(self, kind: str, speed: float, brake: float, wheel: float) -> np.ndarray:
        from pipeline.sim.dynamics import SingleTrack

        def snap(value: float, step: float) -> float:
            return round(value / step) * step

        key = (kind, snap(speed, self.SPEED_STEP_MPS), snap(brake, self.BRAKE_STEP_MPS2), snap(wheel, self.WHEEL_STEP_RAD))
        if key not in self._cache:
            car = SingleTrack(self.params, 0.0, 0.0, 0.0, key[1])
            car.brake, car.delta = key[2], key[3]
            steer, accel = (0.0, -self.params.max_decel_mps2) if kind == "brake" else (self.params.max_steering_rad, 0.0)
            rows = []
            for _ in range(self.max_steps):
                car.step(steer, accel, self.dt_s)
                rows.append((car.x, car.y, car.psi))
            self._cache[key] = np.array(rows)
        return self._cache[key]

    def brake(self, speed: float, steps: int, actuators=(0.0, 0.0)) -> np.ndarray:
        return self._run("brake", speed, *actuators)[:steps]

    def swerve_right(self, speed: float, steps: int, actuators=(0.0, 0.0)) -> np.ndarray:
        return self._run("swerve", speed, *actuators)[:steps]

    def swerve_left(self, speed: float, steps: int, actuators=(0.0, 0.0)) -> np.ndarray:
        brake, wheel = actuators
        return self._run("swerve", speed, brake, -wheel)[:steps] * np.array([1.0, -1.0, -1.0])


_MANOEUVRES: dict[tuple, PhysicsManoeuvres] = {}


def manoeuvres_of(params, dt_s: float, max_steps: int) -> PhysicsManoeuvres:
    """This process's `PhysicsManoeuvres` for a car (`VehicleParams`) and step: every tracker of
    the process shares its profiles (a run split into shares on one worker computes each once)."""
    key = (params, dt_s, max_steps)
    if key not in _MANOEUVRES:
        _MANOEUVRES[key] = PhysicsManoeuvres(params, dt_s, max_steps)
    return _MANOEUVRES[key]


class Criticality:
    """Per-episode criticality of an evaluation (an `on_step` tracker like `evaluation.MinTTC`):
    records the truth of every vehicle after each step and, when the episode ends, its
    `MEASURES` (`per_episode`, one dict each)."""

    def __init__(self):
        self.per_episode: list[dict[str, float]] = []
        self._rows: list[tuple] = []

    def on_step(self, env, obs, action) -> None:
        truth = env.state_matrix()
        car = env.vehicle.dynamics
        headings = np.array([v.heading for v in env.road.vehicles])
        self._rows.append((truth[:, 0:2], truth[:, 2:4], truth[:, 4:6], headings, (car.brake, car.delta)))
        if env.steps >= env.max_steps or env.collision is not None:
            self.per_episode.append(self._summary(env))
            self._rows = []

    def _summary(self, env) -> dict[str, float]:
        from pipeline.sim.env import DT_S

        m = manoeuvres_of(env.scenario.vehicle_params(), DT_S, int(round(HORIZON_S / DT_S)))
        pos, vel, acc, heading, actuators = (np.array(x) for x in zip(*self._rows))
        sc = env.scenario
        return episode_criticality(pos, vel, acc, heading, DT_S, sc.lane_width_m, m.brake, [m.swerve_left, m.swerve_right],
                                   actuators=actuators)  # fmt: skip


def distribution_metrics(per_episode: list[dict[str, float]]) -> dict[str, float]:
    """A run's distribution of each measure: its 5th, 50th and 95th percentile over the episodes
    where it is finite, how many those are (`<measure>_finite`), and for TTB and TTS how many
    episodes had a step past the point of no return (`<measure>_past`: -inf)."""
    out: dict[str, float] = {}
    for name in MEASURES:
        values = np.array([e[name] for e in per_episode], dtype=float)
        finite = values[np.isfinite(values)]
        out[f"crit_{name}_finite"] = int(len(finite))
        if name in ("ttb_min_s", "tts_min_s"):
            out[f"crit_{name}_past"] = int(np.sum(values == -np.inf))
        for q in (5, 50, 95):
            if len(finite):
                out[f"crit_{name}_p{q:02d}"] = float(np.percentile(finite, q))
    return out
