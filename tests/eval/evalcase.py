"""A protocol with round numbers for evaluation tests (imported by conftest and tests)."""

from __future__ import annotations

from gcs.eval.protocol import Protocol


def make_protocol(**overrides) -> Protocol:
    data = {
        "name": "test",
        "reach_tolerance_m": 0.5,
        "late_window_s": 2.0,
        "terminal_window_s": 1.0,
        "hold_window_s": 1.0,
        "max_sample_gap_s": 0.25,
        "strict": {"eps_p_m": 0.1, "eps_yaw_rad": 0.1, "eps_v_mps": 0.1, "t1_s": 4.0, "t2_s": 6.0},
        "grace": {"r_p_m": 0.3, "r_yaw_rad": 0.3, "dwell_s": 1.0},
    }
    for k, v in overrides.items():
        if isinstance(v, dict):
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    return Protocol.model_validate(data)
