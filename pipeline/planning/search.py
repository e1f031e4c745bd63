"""Search for an escape on copies of the true simulator (no learned model): the calibration
of the scenarios.

`copy.deepcopy` of the environment is cheap (0.40 ms idle: it shares the read-only lanes and
spaces, and `pipeline.sim.copies` skips the copy module's per-item cost) and carries the RNG, so a rollout on a copy is exactly what the real episode would do
with the same actions. `find_escape` runs a beam search over piecewise-constant action
sequences that proves a seed solvable; the oracle planner
(`pipeline.planning.dynamics.TrueDynamics`) rolls copies the same way. It lives in `planning`
(not `sim`) because it ranks by the TTC cost: the simulator knows no planner.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from pipeline.planning.cost import TTCCost
from pipeline.sim.actions import KEEP, N_ACTIONS
from pipeline.sim.env import SIMULATION_HZ, CrashImminentEnv
from pipeline.sim.features import STATE, STATE_FEATURES

VY, AX = STATE_FEATURES.index("vy"), STATE_FEATURES.index("ax")


SEARCH_COST = TTCCost(t_safe_s=5.0, d_s_m=2.0, lam=0.3, edge_margin_m=1.0, circles=1)
"""How the beam search ranks its children: the authors' single-circle TTC cost (the calibration
tables were measured with it)."""


def state_cost(env: CrashImminentEnv, cost: TTCCost) -> float:
    """TTC cost of the environment's current state."""
    return float(cost.of_states(env.state_matrix()[:, STATE], env.road_edges_y))


@dataclass
class Escape:
    """A found action sequence (None if none was found) and how many env steps the search took."""

    actions: list[int] | None
    sim_steps: int


def _coast_to_end(env: CrashImminentEnv) -> int | None:
    """If keep/keep from here (on a copy) reaches the end safely, the number of steps; else None."""
    probe = copy.deepcopy(env)
    for k in range(probe.max_steps - probe.steps):
        _, _, terminated, truncated, _ = probe.step(KEEP)
        if terminated:
            return None
        if truncated:
            return k + 1
    return 0


def beam_search(
    env: CrashImminentEnv,
    *,
    segment_steps: int = 5,
    beam_width: int = 6,
    cost: TTCCost | None = None,
) -> Escape:
    """Beam search from the env's current state for an action sequence that reaches the
    end of the episode with no collision.

    Sequences are built from segments of `segment_steps` equal actions; at each depth every
    surviving beam member is extended by all 9 actions, crashed children are dropped and the
    `beam_width` children with the lowest TTC cost are kept. Whenever a kept child has its
    wheel centred, keep/keep to the end is tried on a copy (a cheap way to stop early once
    the danger has passed). The env itself is not modified.
    """
    cost = cost or SEARCH_COST
    beams: list[tuple[CrashImminentEnv, list[int]]] = [(copy.deepcopy(env), [])]
    sim_steps = 0
    while beams:
        children: list[tuple[float, CrashImminentEnv, list[int]]] = []
        for state, seq in beams:
            for action in range(N_ACTIONS):
                child = copy.deepcopy(state)
                for k in range(segment_steps):
                    _, _, terminated, truncated, _ = child.step(action)
                    sim_steps += 1
                    if terminated:
                        break
                    if truncated:
                        return Escape(seq + [action] * (k + 1), sim_steps)
                else:
                    children.append((state_cost(child, cost), child, seq + [action] * segment_steps))
        children.sort(key=lambda c: c[0])
        beams = [(child, seq) for _, child, seq in children[:beam_width]]
        for child, seq in beams:
            if child.controls.steering == 0.0:
                coast = _coast_to_end(child)
                sim_steps += child.max_steps - child.steps
                if coast is not None:
                    return Escape(seq + [KEEP] * coast, sim_steps)
    return Escape(None, sim_steps)


SEGMENT_STEPS = (5, 4, 6, 3, 8)
"""The segment lengths `find_escape` tries, in order. One length is a heuristic's blind spot: at
25 m/s in side_left, 5-step segments alone found escapes in 81 of 100 seeds; of the 19 left, 4-,
6-, 3- and 8-step segments found 18 (the README's calibration table). 5 comes first, so a seed
that 5-step segments solve gets the same escape as before."""


def find_escape(env: CrashImminentEnv, *, beam_widths=(6, 16, 40), segment_steps=SEGMENT_STEPS) -> Escape:
    """`beam_search` with each of `segment_steps` (an int or a sequence, tried in order) and,
    for each, growing beam widths, until one finds an escape."""
    total = 0
    for steps in (segment_steps,) if isinstance(segment_steps, int) else segment_steps:
        for width in beam_widths:
            found = beam_search(env, beam_width=width, segment_steps=steps)
            total += found.sim_steps
            if found.actions is not None:
                return Escape(found.actions, total)
    return Escape(None, total)


def replay(env: CrashImminentEnv, actions: list[int]) -> dict:
    """Execute `actions` on `env` (in place) and return the final info dict."""
    info: dict = {}
    for action in actions:
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return info


ERRANT_ROLES = ("at_fault",)
"""The roles whose departure from steady driving is a family's error. Every family scripts its
error on the `at_fault` driver; the others drive by IDM and brake as traffic makes them (with
the hard preset's background traffic, the `lead` decelerates past `ONSET_DECEL_MPS2` in the first
0.3 s of most episodes), so counting them would start a reacting driver's search, with the true
simulator's foreknowledge of the scripted error, before anything shows it."""
ONSET_LATERAL_MPS = 0.2  # [m/s] lateral speed that shows a lane change or a drift has begun
ONSET_DECEL_MPS2 = 1.0  # [m/s^2] deceleration that shows hard braking has begun


def error_visible(env: CrashImminentEnv) -> bool:
    """Whether a driver of `ERRANT_ROLES` (the at-fault one) now moves laterally faster than
    `ONSET_LATERAL_MPS` or decelerates harder than `ONSET_DECEL_MPS2` (the true states, as the
    observation computes them)."""
    states = env.state_matrix()[:, STATE]
    rows = [i for i, role in enumerate(env.vehicle_roles) if role in ERRANT_ROLES]
    return bool((np.abs(states[rows, VY]) > ONSET_LATERAL_MPS).any() or (states[rows, AX] < -ONSET_DECEL_MPS2).any())


def keep_until_error(env: CrashImminentEnv, delay_s: float) -> list[int] | None:
    """Drive `env` (in place) keep/keep until the error is visible (`error_visible`) and
    `delay_s` more; returns the actions taken, or None if the CAV crashed first. An episode
    that ends with no error visible returns its actions (there was nothing to react to)."""
    actions: list[int] = []
    while not error_visible(env):
        _, _, terminated, truncated, _ = env.step(KEEP)
        actions.append(KEEP)
        if terminated:
            return None
        if truncated:
            return actions
    for _ in range(int(round(delay_s * SIMULATION_HZ))):
        _, _, terminated, truncated, _ = env.step(KEEP)
        actions.append(KEEP)
        if terminated:
            return None
        if truncated:
            break
    return actions


def escapes(env: CrashImminentEnv, seed: int, reactive_delay_s: float | None = None, **search_kwargs) -> bool:
    """Whether `find_escape` finds a collision-free sequence from `env` reset to `seed`, and
    that sequence, replayed on a fresh reset, succeeds.

    `reactive_delay_s`: the search starts only after keep/keep up to `delay_s` after the error
    became visible (`keep_until_error`), i.e. whether a driver who reacts then, and not before,
    can still escape. The calibration's search (None) starts at the first step and so may
    use what it cannot yet see: the scripted timing of the error."""
    env.reset(seed=int(seed))
    prefix: list[int] = []
    if reactive_delay_s is not None:
        prefix = keep_until_error(env, reactive_delay_s)
        if prefix is None:
            return False
        if env.steps >= env.max_steps:
            return env.collision is None
    found = find_escape(env, **search_kwargs)
    if found.actions is None:
        return False
    env.reset(seed=int(seed))
    return bool(replay(env, prefix + found.actions).get("success"))


def escape_rate(
    family: str, speed: float, seeds, scenario: dict | None = None, reactive_delay_s: float | None = None, **search_kwargs
) -> tuple[float, list[int]]:
    """Fraction of `seeds` that `escapes` (found and replay-confirmed), with `scenario` keys on
    top of the family and speed (e.g. the hard preset's traffic). Returns (rate, failed seeds)."""
    env = CrashImminentEnv(config={**(scenario or {}), "family": family, "speed": speed})
    seeds = list(seeds)
    failed = [int(seed) for seed in seeds if not escapes(env, seed, reactive_delay_s, **search_kwargs)]
    return 1.0 - len(failed) / max(len(seeds), 1), failed
