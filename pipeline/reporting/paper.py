"""Reference figures from the authors' published results files (see shared NOTES).

Success rates there count only collisions with other vehicles (hitting the road side counted
as a success); ours count any collision or leaving the road as a failure.
"""

SUCCESS_RANGES = {  # (speed [m/s], h [steps]) -> (low, high) success rate over their n values
    (20, 3): (0.95, 1.0),
    (20, 10): (0.75, 0.9),
    (25, 3): (0.75, 0.95),
    (15, 1): (0.4, 0.4),
    (20, 1): (0.4, 0.4),
    (25, 1): (0.4, 0.4),
}
DECISION_MS = {(10, 3): 7.7, (10, 5): 19.0, (30, 10): 57.0}  # (n, h) -> per-step planning time on their CPU
