"""The truth monitor: separations, collisions and obstacle incursions, every pair and every fine sample."""

import math

import numpy as np

from mission.obstacles import Obstacle
from sim.truth import TruthMonitor

OBSTACLES = (Obstacle(100.0, 200.0, 300.0), Obstacle(-500.0, 50.0, 120.0))


def test_two_aircraft_passing_within_the_collision_distance_between_control_samples():
    truth = TruthMonitor(2, (), collision_distance_m=30.0)
    s = np.linspace(0.0, 1.0, 11)
    paths = np.stack([np.column_stack([-500 + 1000 * s, np.zeros(11)]),  # east-bound ... west-bound, 20 m apart
                      np.column_stack([500 - 1000 * s, np.full(11, 20.0)])], axis=1)
    truth.observe_step(paths)
    assert truth.min_separation_m == 20.0 and truth.collisions == 1


def test_every_pair_and_sample_as_counted_one_by_one():
    rng = np.random.default_rng(3)
    for vehicles in (1, 3, 12):
        truth = TruthMonitor(vehicles, OBSTACLES, collision_distance_m=30.0)
        separation, collisions, clearance, incursions = math.inf, 0, np.full(vehicles, math.inf), 0
        for _ in range(20):
            paths = rng.normal(size=(11, vehicles, 2)) * rng.uniform(10.0, 800.0)
            truth.observe_step(paths)
            for i in range(vehicles):
                for j in range(i + 1, vehicles):
                    d = min(math.hypot(*(paths[k, i] - paths[k, j])) for k in range(11))
                    separation, collisions = min(separation, d), collisions + (d < 30.0)
                c = min(math.hypot(*(paths[k, i] - (o.north_m, o.east_m))) - o.radius_m for k in range(11) for o in OBSTACLES)
                clearance[i], incursions = min(clearance[i], c), incursions + (c < 0)
        assert truth.collisions == collisions and truth.obstacle_incursions == incursions
        assert (truth.min_separation_m == separation == math.inf) or math.isclose(truth.min_separation_m, separation,
                                                                                   rel_tol=1e-12)
        np.testing.assert_allclose(truth.per_vehicle_min_clearance_m, clearance, rtol=1e-12)
        assert truth.min_obstacle_clearance_m == truth.per_vehicle_min_clearance_m.min()
