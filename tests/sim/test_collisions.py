"""`clearly_apart`, the scalar pre-test in front of highway-env's polygon collision test: it may
only ever clear pairs that highway-env's own test also finds apart (now and after dt)."""

from __future__ import annotations

import numpy as np
from highway_env import utils
from highway_env.vehicle.kinematics import Vehicle

from pipeline.sim.env import DT_S
from pipeline.sim.vehicles import clearly_apart


def random_pair(rng: np.random.Generator) -> tuple[Vehicle, Vehicle]:
    """Two cars within a few metres of each other, at any headings and speeds: every kind of
    near pair (overlapping, touching, a lane apart, about to touch)."""
    a = Vehicle(None, [0.0, 0.0], heading=rng.normal(0, 0.3), speed=rng.uniform(0, 30))
    b = Vehicle(None, rng.uniform([-8, -5], [8, 5]), heading=rng.normal(0, 0.3), speed=rng.uniform(0, 30))
    return a, b


def test_it_clears_only_pairs_highway_env_finds_apart():
    rng = np.random.default_rng(0)
    cleared = contacts = 0
    for _ in range(5000):
        a, b = random_pair(rng)
        intersecting, will_intersect, _ = utils.are_polygons_intersecting(a.polygon(), b.polygon(), a.velocity * DT_S, b.velocity * DT_S)
        if clearly_apart(a, b, DT_S):
            cleared += 1
            assert not intersecting and not will_intersect, (a.position, a.heading, b.position, b.heading)
        contacts += intersecting or will_intersect
    # not vacuous: most pairs are cleared, and many are contacts it had to leave to highway-env
    assert cleared > 2500 and contacts > 500


def test_touching_and_barely_apart_pairs_go_to_highway_env():
    a = Vehicle(None, [0.0, 0.0], heading=0.0, speed=20.0)
    for gap in (0.0, 1e-9, 1e-7):  # side by side, a gap at most the margin: not cleared
        b = Vehicle(None, [0.0, Vehicle.WIDTH + gap], heading=0.0, speed=20.0)
        assert not clearly_apart(a, b, DT_S)
    b = Vehicle(None, [0.0, Vehicle.WIDTH + 0.01], heading=0.0, speed=20.0)
    assert clearly_apart(a, b, DT_S)
    closing = Vehicle(None, [Vehicle.LENGTH + 0.5, 0.0], heading=0.0, speed=5.0)  # 0.5 m ahead, closing at 15 m/s
    assert not clearly_apart(a, closing, DT_S)  # apart now, not after dt (0.75 m of closing)


def test_the_edge_pre_test_clears_only_footprints_the_edge_does_not_touch():
    # ScenarioRoad skips a road edge's collision test when `clearly_inside` holds: it must then
    # be one that RoadEdge.touches rejects, at every heading, right up to the line
    from pipeline.sim.vehicles import RoadEdge

    rng = np.random.default_rng(1)
    edges = [RoadEdge(None, -2.0, -1, 900.0, -100.0), RoadEdge(None, 10.0, +1, 900.0, -100.0)]
    cleared = touching = 0
    for _ in range(5000):
        edge = edges[rng.integers(2)]
        heading = float(rng.choice([0.0, rng.normal(0, 0.3), rng.uniform(-np.pi, np.pi)]))
        y = edge.line_y_m - edge.side * rng.uniform(-1.0, 4.0)
        car = Vehicle(None, [0.0, y], heading=heading, speed=20.0)
        if edge.clearly_inside(car, y):
            cleared += 1
            assert not edge.touches(car), (y, heading, edge.side)
        touching += edge.touches(car)
    assert cleared > 1500 and touching > 1000  # both kinds, many of each
    car = Vehicle(None, [0.0, -1.0], heading=0.0, speed=20.0)  # its side exactly on the low-y line
    assert edges[0].touches(car) and not edges[0].clearly_inside(car, -1.0)
