"""TTCCost against hand-computed cases: the paper's closed form (circles=1, eq. 4-6) and the
3-circle footprint model."""

import numpy as np
import pytest

from pipeline.planning.cost import TTCCost

PAPER = dict(t_safe_s=5.0, d_s_m=2.0, lam=0.3, edge_margin_m=1.0, circles=1)  # the authors' values


def paper_cost(**overrides) -> TTCCost:
    """The authors' single-circle cost (conf/planner/cost/paper.yaml), with `overrides`."""
    return TTCCost(**{**PAPER, **overrides})

EDGES = (-2.0, 10.0)  # the road edge lines of the 3 x 4 m lanes (lane centres y = 0, 4, 8)
FAR_EDGES = (-1e4, 1e4)  # edges so far away they never matter


def ttc1(dx, dv, **kw):
    """Single-circle TTC of HDV j relative to the CAV i (dx = x_j - x_i, dv = v_j - v_i)."""
    c = paper_cost(**kw)
    return float(c.pair_ttc(np.asarray(dx, float), np.asarray(dv, float), c.d_s_m))


# --- eq. 4, one circle per vehicle ----------------------------------------------------------


def test_head_on_closing_matches_the_closed_form():
    # CAV at the origin at 20 m/s, HDV 30 m ahead at -10 m/s: dx = (30, 0), dv = (-30, 0),
    # proj(dv, dx) = -30, so TTC = -(30 - 2) / -30 = 28 / 30 s.
    assert ttc1([30.0, 0.0], [-30.0, 0.0]) == pytest.approx(28.0 / 30.0)
    c = paper_cost()
    ttc = c.vehicle_ttc(np.array([0.0, 0.0]), np.array([20.0, 0.0]), np.array([30.0, 0.0]), np.array([-10.0, 0.0]))
    assert float(ttc) == pytest.approx(28.0 / 30.0)
    # the cost is 1 / TTC; the CAV has no lateral speed so the edges add nothing
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[30.0, 4.0]]), np.array([[-10.0, 0.0]]), EDGES)
    assert float(cost) == pytest.approx(30.0 / 28.0)


def test_oblique_closing_uses_the_projection_on_the_line_of_centres():
    # dx = (6, 8) (|dx| = 10), dv = (-3, -4): proj = (-18 - 32) / 10 = -5, TTC = (10 - 2) / 5
    assert ttc1([6.0, 8.0], [-3.0, -4.0]) == pytest.approx(1.6)
    # only the component of dv along dx counts: add a perpendicular (8, -6) -> same TTC
    assert ttc1([6.0, 8.0], [-3.0 + 8.0, -4.0 - 6.0]) == pytest.approx(1.6)
    # the TTC is symmetric in which vehicle is i and which is j
    assert ttc1([-6.0, -8.0], [3.0, 4.0]) == pytest.approx(1.6)


def test_receding_pair_is_infinite_and_costs_nothing():
    c = paper_cost()
    assert ttc1([30.0, 0.0], [10.0, 0.0]) == np.inf  # the one ahead is faster
    assert ttc1([-30.0, 0.0], [-10.0, 0.0]) == np.inf  # the one behind is slower
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[30.0, 4.0]]), np.array([[30.0, 0.0]]), EDGES)
    assert float(cost) == 0.0


def test_parallel_motion_is_infinite():
    assert ttc1([0.0, 4.0], [0.0, 0.0]) == np.inf  # side by side at equal speed
    assert ttc1([0.0, 4.0], [5.0, 0.0]) == np.inf  # relative motion perpendicular to dx: proj = 0
    assert ttc1([20.0, 0.0], [0.0, 0.0]) == np.inf  # same lane, same speed


def test_inside_the_safety_distance_is_clamped_to_the_floor():
    c = paper_cost()
    for dv in ([-5.0, 0.0], [0.0, 0.0], [5.0, 0.0]):  # closing, still or receding: all inside d_s
        assert ttc1([1.5, 0.0], dv) == pytest.approx(c.ttc_floor_s)
    assert ttc1([2.0, 0.0], [1.0, 0.0]) == pytest.approx(c.ttc_floor_s)  # exactly at d_s
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[1.5, 4.0]]), np.array([[20.0, 0.0]]), EDGES)
    assert np.isfinite(cost) and float(cost) == pytest.approx(1.0 / c.ttc_floor_s) == pytest.approx(1000.0)
    assert ttc1([1.5, 0.0], [-5.0, 0.0], ttc_floor_s=0.01) == pytest.approx(0.01)


def test_very_short_ttc_outside_d_s_is_not_below_the_floor():
    # gap 0.001 m closing at 100 m/s: 1e-5 s, clamped up to the 1e-3 s floor
    assert ttc1([2.001, 0.0], [-100.0, 0.0]) == pytest.approx(1e-3)


def test_at_or_beyond_t_safe_is_infinite():
    assert ttc1([100.0, 0.0], [-10.0, 0.0]) == np.inf  # (100 - 2) / 10 = 9.8 s > 5 s
    assert ttc1([52.0, 0.0], [-10.0, 0.0]) == np.inf  # exactly 5 s: ignored too
    assert ttc1([51.0, 0.0], [-10.0, 0.0]) == pytest.approx(4.9)  # just inside the horizon
    assert ttc1([100.0, 0.0], [-10.0, 0.0], t_safe_s=10.0) == pytest.approx(9.8)


def test_vehicle_terms_add_up_over_hdvs():
    c = paper_cost()
    hdv_pos = np.array([[30.0, 4.0], [51.0, 4.0], [-20.0, 4.0]])
    hdv_vel = np.array([[-10.0, 0.0], [10.0, 0.0], [30.0, 0.0]])
    # TTCs 28/30 s, (51-2)/10 = 4.9 s, and the one behind closing at 10 m/s: (20-2)/10 = 1.8 s
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), hdv_pos, hdv_vel, EDGES)
    assert float(cost) == pytest.approx(30.0 / 28.0 + 1.0 / 4.9 + 1.0 / 1.8)


# --- eq. 5, the road edges: only the CAV's own velocity counts ------------------------------


def edge_cost(y, vy, lam=0.3, edges=EDGES, hdv_vel=(20.0, 0.0), **kw):
    c = paper_cost(lam=lam, **kw)
    hdv = np.array([[1000.0, 4.0]])  # far ahead, never a vehicle term
    return float(c(np.array([0.0, y]), np.array([20.0, vy]), hdv, np.array([hdv_vel]), edges))


def test_edge_ttc_is_lateral_gap_less_margin_over_lateral_speed():
    # CAV at y = 6 moving towards the y = 10 edge at 2 m/s: TTC = (|10 - 6| - 1) / 2 = 1.5 s;
    # it recedes from the y = -2 edge (infinite). cost = lambda / 1.5
    assert edge_cost(6.0, 2.0) == pytest.approx(0.3 / 1.5)
    # towards the low edge: (|-2 - 2| - 1) / 1 = 3 s
    assert edge_cost(2.0, -1.0) == pytest.approx(0.3 / 3.0)
    assert edge_cost(6.0, 2.0, edge_margin_m=2.0) == pytest.approx(0.3 / 1.0)  # (4 - 2) / 2
    # the HDV's lateral velocity plays no part in the edge terms
    assert edge_cost(6.0, 2.0, hdv_vel=(20.0, 7.0)) == pytest.approx(0.3 / 1.5)


def test_edge_terms_vanish_without_lateral_motion_or_beyond_t_safe():
    assert edge_cost(4.0, 0.0) == 0.0
    assert edge_cost(4.0, 1.0) == 0.0  # (6 - 1) / 1 = 5 s: at T_safe, ignored
    assert edge_cost(4.0, 1.25) == pytest.approx(0.3 / 4.0)  # 5 / 1.25 = 4 s


def test_edge_inside_the_margin_is_the_floor():
    # y = 9.5: 0.5 m from the edge, less than the 1 m half width: TTC floor, even moving away
    assert edge_cost(9.5, -1.0) == pytest.approx(0.3 / 1e-3)


def test_lambda_weights_the_static_terms_only():
    base = edge_cost(6.0, 2.0, lam=1.0)
    assert base == pytest.approx(1.0 / 1.5)
    assert edge_cost(6.0, 2.0, lam=0.0) == 0.0
    assert edge_cost(6.0, 2.0, lam=0.25) == pytest.approx(0.25 * base)
    # a vehicle term is not scaled by lambda
    for lam in (0.0, 1.0, 3.0):
        c = paper_cost(lam=lam)
        cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[30.0, 4.0]]), np.array([[-10.0, 0.0]]), EDGES)
        assert float(cost) == pytest.approx(30.0 / 28.0)


# --- batches ----------------------------------------------------------------------------------


def test_batch_of_shape_b_h_gives_b_h_costs_equal_to_one_at_a_time():
    rng = np.random.default_rng(0)
    b, h, m = 4, 3, 3
    cav_pos = np.stack([rng.uniform(-5, 5, (b, h)), rng.uniform(0, 8, (b, h))], axis=-1)
    cav_vel = np.stack([rng.uniform(15, 25, (b, h)), rng.uniform(-3, 3, (b, h))], axis=-1)
    hdv_pos = np.stack([rng.uniform(-15, 15, (h, m)), rng.uniform(0, 8, (h, m))], axis=-1)[None]  # (1, H, M, 2)
    hdv_vel = np.stack([rng.uniform(10, 30, (h, m)), rng.uniform(-3, 3, (h, m))], axis=-1)[None]
    for circles in (1, 3):
        c = paper_cost(circles=circles, d_s_m=0.5 if circles == 3 else 2.0)
        out = c(cav_pos, cav_vel, hdv_pos, hdv_vel, EDGES)
        assert out.shape == (b, h)
        assert np.all(np.isfinite(out)) and np.all(out >= 0)
        expect = np.array(
            [[float(c(cav_pos[i, t], cav_vel[i, t], hdv_pos[0, t], hdv_vel[0, t], EDGES)) for t in range(h)] for i in range(b)]
        )
        np.testing.assert_allclose(out, expect)
    assert np.any(out > 0)  # the random scene is not all safe


# --- three circles per 5 m x 2 m car --------------------------------------------------------


def three_circle_reference(pos_i, vel_i, pos_j, vel_j, d_s, t_safe=5.0, floor=1e-3):
    """Brute force: circles at -5/3, 0, +5/3 m along each heading, radius hypot(5/6, 1)."""
    radius = np.hypot(5.0 / 6.0, 1.0)
    best = np.inf
    for oi in (-5.0 / 3.0, 0.0, 5.0 / 3.0):
        for oj in (-5.0 / 3.0, 0.0, 5.0 / 3.0):
            ci = pos_i + oi * vel_i / np.linalg.norm(vel_i)
            cj = pos_j + oj * vel_j / np.linalg.norm(vel_j)
            dx, dv = cj - ci, vel_j - vel_i
            dist = np.linalg.norm(dx)
            gap = dist - (2 * radius + d_s)
            closing = -dv @ dx / dist
            if gap <= 0:
                ttc = floor
            elif closing > 0:
                ttc = max(gap / closing, floor)
            else:
                ttc = np.inf
            best = min(best, ttc if ttc < t_safe else np.inf)
    return best


def test_three_circle_head_on_is_front_to_front():
    c = paper_cost(circles=3, d_s_m=0.5)
    ttc = c.vehicle_ttc(np.array([0.0, 0.0]), np.array([20.0, 0.0]), np.array([30.0, 0.0]), np.array([-10.0, 0.0]))
    # front circles 5/3 m ahead of each centre; pair safety distance 2 hypot(5/6, 1) + 0.5
    expect = (30.0 - 2 * 5.0 / 3.0 - (2 * np.hypot(5.0 / 6.0, 1.0) + 0.5)) / 30.0
    assert float(ttc) == pytest.approx(expect)


def test_three_circles_see_a_side_swipe_the_single_circle_misses():
    # the at-fault car 1 m ahead in the adjacent lane, 4 m to the side, moving towards the CAV
    # at 1 m/s laterally and 5 m/s faster: centre to centre the pair recedes (dv.dx = 5 - 4 > 0)
    cav_p, cav_v = np.array([0.0, 4.0]), np.array([20.0, 0.0])
    hdv_p, hdv_v = np.array([1.0, 0.0]), np.array([25.0, 1.0])
    assert float(paper_cost().vehicle_ttc(cav_p, cav_v, hdv_p, hdv_v)) == np.inf  # the paper's model
    assert float(paper_cost(d_s_m=0.5).vehicle_ttc(cav_p, cav_v, hdv_p, hdv_v)) == np.inf
    three = float(paper_cost(circles=3, d_s_m=0.5).vehicle_ttc(cav_p, cav_v, hdv_p, hdv_v))
    assert np.isfinite(three) and three < 1.0
    assert three == pytest.approx(three_circle_reference(cav_p, cav_v, hdv_p, hdv_v, d_s=0.5))
    cost = paper_cost(circles=3, d_s_m=0.5)(cav_p, cav_v, hdv_p[None], hdv_v[None], EDGES)
    assert float(cost) == pytest.approx(1.0 / three)
    # at equal longitudinal speed both models see it, the footprint one sooner
    hdv_v = np.array([20.0, 1.0])
    one = float(paper_cost(d_s_m=0.5).vehicle_ttc(cav_p, cav_v, hdv_p, hdv_v))
    three = float(paper_cost(circles=3, d_s_m=0.5).vehicle_ttc(cav_p, cav_v, hdv_p, hdv_v))
    assert three == pytest.approx(three_circle_reference(cav_p, cav_v, hdv_p, hdv_v, d_s=0.5))
    assert np.isfinite(one) and three < one


def test_three_circles_far_ahead_same_lane_equal_speed_costs_nothing():
    c = paper_cost(circles=3, d_s_m=0.5)
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[40.0, 4.0]]), np.array([[20.0, 0.0]]), EDGES)
    assert float(cost) == 0.0
    # the same car alongside in the next lane at equal speed: no closing, no cost either
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[0.0, 0.0]]), np.array([[20.0, 0.0]]), EDGES)
    assert float(cost) == 0.0
    # but bumper to bumper (6 m centre to centre, 1 m apart) is inside the footprints' distance
    cost = c(np.array([0.0, 4.0]), np.array([20.0, 0.0]), np.array([[6.0, 4.0]]), np.array([[20.0, 0.0]]), EDGES)
    assert float(cost) == pytest.approx(1.0 / c.ttc_floor_s)


def test_three_circles_match_the_brute_force_reference_in_any_direction():
    # both vehicles moving obliquely (the CAV too), at random, batched
    rng = np.random.default_rng(7)
    n = 200
    pos_i = rng.uniform(-3, 3, (n, 2))
    vel_i = np.stack([rng.uniform(5, 25, n), rng.uniform(-4, 4, n)], axis=-1)
    pos_j = pos_i + rng.uniform(-12, 12, (n, 2))
    vel_j = np.stack([rng.uniform(-25, 25, n), rng.uniform(-6, 6, n)], axis=-1)
    c = paper_cost(circles=3, d_s_m=0.5)
    got = c.vehicle_ttc(pos_i, vel_i, pos_j, vel_j)
    assert got.shape == (n,)
    expect = np.array([three_circle_reference(pos_i[k], vel_i[k], pos_j[k], vel_j[k], d_s=0.5) for k in range(n)])
    np.testing.assert_allclose(got, expect, rtol=1e-9)
    finite = np.isfinite(expect) & (expect > c.ttc_floor_s)
    assert finite.sum() > 20  # the sample exercises the closed form, not only the edge cases


def test_three_circles_at_rest_use_the_x_heading():
    c = paper_cost(circles=3, d_s_m=0.5)
    # two stopped cars 6 m apart along x overlap (front circle at 1.67 m, rear at 6 - 1.67 m)
    ttc = c.vehicle_ttc(np.zeros(2), np.zeros(2), np.array([6.0, 0.0]), np.zeros(2))
    assert float(ttc) == pytest.approx(c.ttc_floor_s)
    # the same 6 m apart across the road: centre circles only, 6 > 2 r + d_s, no motion: safe
    assert float(c.vehicle_ttc(np.zeros(2), np.zeros(2), np.array([0.0, 6.0]), np.zeros(2))) == np.inf


@pytest.mark.parametrize("circles", [1, 3])
def test_far_vehicles_are_left_out_without_changing_a_bit(circles, monkeypatch):
    """The cost with the reach test equals the cost of every vehicle, bit for bit, on scenes
    with near and far HDVs (background traffic), and the reach test does leave vehicles, and
    far steps of near vehicles, out."""
    from pipeline.planning.cost import TTCCost

    rng = np.random.default_rng(0)
    cost = TTCCost(t_safe_s=5.0, d_s_m=1.0, lam=0.3, edge_margin_m=1.0, circles=circles)
    cav_pos = rng.normal([0, 4], [3, 1], size=(39, 20, 2))
    cav_vel = rng.normal([25, 0], [2, 1], size=(39, 20, 2))
    far = np.stack([rng.choice([-1, 1], size=8) * rng.uniform(60, 150, size=8), rng.uniform(0, 8, size=8)], axis=-1)  # (8, 2)
    ahead = np.stack([rng.uniform(20, 35, size=3), np.full(3, 4.0)], axis=-1)  # closing at 6-9 m/s: TTC 2-5 s
    hdv_pos = np.concatenate([rng.normal([0, 4], [8, 3], size=(39, 20, 3, 2)), ahead + rng.normal(0, 0.5, size=(39, 20, 3, 2)),
                              far + rng.normal(0, 1, size=(39, 20, 8, 2))], axis=2)  # fmt: skip
    hdv_vel = rng.normal([25, 0], [3, 1], size=(39, 20, 14, 2))
    hdv_vel[:, :, 3:6, 0] = rng.uniform(16, 19, size=3)
    near = cost._near(hdv_pos - cav_pos[..., None, :], hdv_vel - cav_vel[..., None, :])  # (39, 20, 14): per scene, step and HDV
    assert near[..., :6].any(axis=(0, 1)).all() and not near[..., 6:].any()
    assert not near[..., :6].all()  # some entries of the near vehicles are left out too
    fast = cost(cav_pos, cav_vel, hdv_pos, hdv_vel, (-2.0, 10.0))
    for broadcast in (False, True):  # the HDV futures of one decision, shared by every sequence
        h_pos, h_vel = (hdv_pos[0], hdv_vel[0]) if broadcast else (hdv_pos, hdv_vel)
        monkeypatch.setattr(TTCCost, "_near", lambda self, d, dv: np.ones(d.shape[:-1], dtype=bool))
        every = cost(cav_pos, cav_vel, h_pos, h_vel, (-2.0, 10.0))
        monkeypatch.undo()
        np.testing.assert_array_equal(cost(cav_pos, cav_vel, h_pos, h_vel, (-2.0, 10.0)), every)
    np.testing.assert_array_equal(fast, cost(cav_pos, cav_vel, hdv_pos, hdv_vel, (-2.0, 10.0)))


def plain_vehicle_ttc(c, pos_i, vel_i, pos_j, vel_j):
    """The cost's TTC as first written: circle pairs as the last two axes, one temporary per
    operation (`TTCCost` now lays the pairs out first and reuses buffers, for speed)."""
    from pipeline.planning.collision import headings

    def ttc_of(dxx, dxy, dvx, dvy, d_s):
        dist = np.sqrt(dxx * dxx + dxy * dxy)
        closing = -(dvx * dxx + dvy * dxy) / np.maximum(dist, 1e-9)
        gap = dist - d_s
        with np.errstate(divide="ignore", invalid="ignore"):
            ttc = np.where(closing > 0, gap / closing, np.inf)
        ttc = np.where(gap <= 0, c.ttc_floor_s, np.maximum(ttc, c.ttc_floor_s))
        return np.where(ttc >= c.t_safe_s, np.inf, ttc)

    d, dv = pos_j - pos_i, vel_j - vel_i
    if c.circles == 1:
        return ttc_of(d[..., 0], d[..., 1], dv[..., 0], dv[..., 1], c.d_s_m)
    offsets, d_s = c._circle_geometry()
    o_i, o_j = offsets[:, None], offsets[None, :]
    (uix, uiy), (ujx, ujy) = headings(vel_i), headings(vel_j)
    dxx = d[..., 0][..., None, None] + o_j * ujx[..., None, None] - o_i * uix[..., None, None]
    dxy = d[..., 1][..., None, None] + o_j * ujy[..., None, None] - o_i * uiy[..., None, None]
    return ttc_of(dxx, dxy, dv[..., 0][..., None, None], dv[..., 1][..., None, None], d_s).min(axis=(-1, -2))


@pytest.mark.parametrize("circles", [1, 3])
def test_the_ttc_equals_the_plain_formula_bit_for_bit(circles):
    """Overlapping, closing, receding, parallel and stopped pairs, batched and broadcast (one CAV
    against many HDVs, as the cost calls it), and a single pair."""
    rng = np.random.default_rng(3)
    n = 4000
    pos_i = rng.normal(0, 2, (n, 2))
    vel_i = np.stack([rng.uniform(0, 30, n), rng.normal(0, 2, n)], axis=-1)
    pos_j = pos_i + rng.normal(0, 10, (n, 2))
    vel_j = np.stack([rng.uniform(0, 30, n), rng.normal(0, 2, n)], axis=-1)
    vel_i[:50] = 0.0  # stopped: the x heading
    vel_j[50:100] = vel_i[50:100]  # parallel: no closing
    c = paper_cost(circles=circles, d_s_m=0.5)
    got = c.vehicle_ttc(pos_i, vel_i, pos_j, vel_j)
    np.testing.assert_array_equal(got, plain_vehicle_ttc(c, pos_i, vel_i, pos_j, vel_j))
    assert np.isfinite(got).sum() > 200 and (got == c.ttc_floor_s).sum() > 5  # both regimes are exercised
    cav_p, cav_v = pos_i[:39, None, :], vel_i[:39, None, :]  # (39, 1, 2) against (11, 2): broadcast
    got = c.vehicle_ttc(cav_p, cav_v, pos_j[:11], vel_j[:11])
    assert got.shape == (39, 11)
    np.testing.assert_array_equal(got, plain_vehicle_ttc(c, *np.broadcast_arrays(cav_p, cav_v, pos_j[:11], vel_j[:11])))
    one = c.vehicle_ttc(pos_i[0], vel_i[0], pos_j[0], vel_j[0])
    np.testing.assert_array_equal(one, plain_vehicle_ttc(c, pos_i[0], vel_i[0], pos_j[0], vel_j[0]))
