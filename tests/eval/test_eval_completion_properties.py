"""Properties of Strict/Grace that must hold for any sampled trace.

Traces are random step signals whose levels sit on both sides of every
threshold, so a fair share of them pass; each test also checks that share,
so no property holds only vacuously.
"""

import numpy as np

from evalcase import make_protocol
from gcs.eval.completion import grace_check, strict_check

DT = 0.05
T = np.round(np.arange(0.0, 8.0 + DT / 2, DT), 10)
LEVELS = np.array([0.02, 0.05, 0.09, 0.1, 0.12, 0.2, 0.29, 0.3, 0.35])  # around 0.1 (strict) and 0.3 (tube)


def step_signal(rng: np.random.Generator) -> np.ndarray:
    k = rng.integers(0, 5)
    cuts = np.sort(rng.choice(T.size, size=k, replace=False))
    levels = rng.choice(LEVELS, size=k + 1, p=None)
    out = np.empty(T.size)
    edges = [0, *cuts.tolist(), T.size]
    for lo, hi, v in zip(edges[:-1], edges[1:], levels):
        out[lo:hi] = v
    return out


def traces(n=400, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield step_signal(rng), step_signal(rng) * 0.9, step_signal(rng)


def test_looser_strict_bounds_never_turn_a_pass_into_a_fail():
    tight = make_protocol()
    s = tight.strict
    loose = make_protocol(strict={"eps_p_m": s.eps_p_m * 1.5, "eps_yaw_rad": s.eps_yaw_rad * 1.5,
                                  "eps_v_mps": s.eps_v_mps * 1.5})
    passed_tight = passed_loose = 0
    for e_p, e_yaw, speed in traces():
        tight_ok = strict_check(T, e_p, e_yaw, speed, tight).passed
        loose_ok = strict_check(T, e_p, e_yaw, speed, loose).passed
        assert loose_ok or not tight_ok
        passed_tight += tight_ok
        passed_loose += loose_ok
    assert 10 <= passed_tight < passed_loose < 400


def test_strict_pass_implies_grace_when_the_tube_is_wider_and_the_dwell_shorter():
    p = make_protocol()  # strict 0.1 over [4, 6] s (2 s); tube 0.3 with a 1 s dwell
    passes = 0
    for e_p, e_yaw, speed in traces():
        if strict_check(T, e_p, e_yaw, speed, p).passed:
            passes += 1
            g = grace_check(T, e_p, e_yaw, p)
            assert g.passed and g.t_g_s <= p.strict.t1_s
    assert passes >= 10


def test_grace_entry_time_is_the_earliest_held_dwell():
    p = make_protocol()
    passes = 0
    for e_p, e_yaw, _ in traces():
        inside = (e_p <= p.grace.r_p_m) & (e_yaw <= p.grace.r_yaw_rad)
        # brute force over every sample time as a candidate T_g
        held = [bool(inside[(T >= t0 - 1e-9) & (T <= t0 + p.grace.dwell_s + 1e-9)].all())
                and t0 + p.grace.dwell_s <= T[-1] + 1e-9 for t0 in T]
        expected = T[held.index(True)] if any(held) else None
        g = grace_check(T, e_p, e_yaw, p)
        assert g.passed == (expected is not None)
        if expected is not None:
            passes += 1
            assert abs(g.t_g_s - expected) < 1e-9
    assert 50 <= passes < 400
