"""Completion semantics: Strict (eq. 8), Grace (eq. 9) and Phase-II failure labels.

All functions take one segment's samples: ``t`` in seconds since the segment
started (the waypoint switch), ``e_p`` = ||p - p_t|| (m), ``e_yaw`` =
|wrap(psi - psi_t)| (rad), ``speed`` = ||v|| (m/s). Every threshold comes from
the :class:`~gcs.eval.protocol.Protocol`.

Sampled data, honestly: "for all t in [T1, T2]" is checked at every sample
inside the window, and the window only counts as observed if the samples
cover it: the first sample is within ``max_sample_gap_s`` of T1, the last
within ``max_sample_gap_s`` of T2, and no two consecutive samples inside are
further apart than that. A window the data does not cover fails, with a reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.eval.protocol import Protocol

# Sample clocks built as k*dt carry float round-off (2.9999999999 for 3.0);
# comparisons of durations against protocol windows allow this much.
_TIME_EPS_S = 1e-9

NEVER_REACHED = "never reached"
RESEPARATION = "re-separation after arrival"
LATE_SETTLING = "late settling"
NEVER_SETTLED = "never settled"
NOT_COVERED = "window not covered"

#: Failure labels from most to least severe (a trial reports its worst segment).
FAILURE_LABELS: tuple[str, ...] = (NOT_COVERED, NEVER_REACHED, RESEPARATION, NEVER_SETTLED, LATE_SETTLING)


@dataclass(frozen=True, slots=True)
class StrictResult:
    passed: bool
    reason: str  # "" when passed
    covered: bool  # False: the data did not cover [T1, T2]

    def __bool__(self) -> bool:
        return self.passed


@dataclass(frozen=True, slots=True)
class GraceResult:
    passed: bool
    t_g_s: float | None  # earliest tube entry that was then held for the dwell
    reason: str


def _as_arrays(*arrays: object) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=float).reshape(-1) for a in arrays]
    n = out[0].shape[0]
    for a in out[1:]:
        if a.shape[0] != n:
            raise ValueError(f"sample arrays differ in length: {[x.shape[0] for x in out]}")
    return out


def window_coverage(t: np.ndarray, t_lo: float, t_hi: float, max_gap_s: float) -> str:
    """Why the samples ``t`` do not cover [t_lo, t_hi] ("" if they do)."""
    inside = t[(t >= t_lo) & (t <= t_hi)]
    if inside.size == 0:
        return f"no samples in [{t_lo:g}, {t_hi:g}] s"
    if inside[0] - t_lo > max_gap_s + _TIME_EPS_S:
        return f"data in [{t_lo:g}, {t_hi:g}] s starts late, at {inside[0]:.3f} s"
    if t_hi - inside[-1] > max_gap_s + _TIME_EPS_S:
        return f"data in [{t_lo:g}, {t_hi:g}] s ends early, at {inside[-1]:.3f} s"
    if inside.size > 1:
        gaps = np.diff(inside)
        k = int(np.argmax(gaps))
        if gaps[k] > max_gap_s + _TIME_EPS_S:
            return f"gap of {gaps[k]:.3f} s in the data at {inside[k]:.3f} s"
    return ""


def strict_check(t, e_p, e_yaw, speed, protocol: Protocol) -> StrictResult:
    """Strict, eq. (8): every sample in [T1, T2] within eps_p, eps_yaw and eps_v."""
    t, e_p, e_yaw, speed = _as_arrays(t, e_p, e_yaw, speed)
    spec = protocol.strict
    gap = window_coverage(t, spec.t1_s, spec.t2_s, protocol.max_sample_gap_s)
    if gap:
        return StrictResult(False, gap, covered=False)
    w = (t >= spec.t1_s) & (t <= spec.t2_s)
    for name, values, bound, unit in (
        ("e_p", e_p, spec.eps_p_m, "m"),
        ("e_yaw", e_yaw, spec.eps_yaw_rad, "rad"),
        ("speed", speed, spec.eps_v_mps, "m/s"),
    ):
        # `not <=` so that NaN samples fail rather than pass.
        bad = w & ~(values <= bound)
        if bad.any():
            k = int(np.argmax(bad))
            return StrictResult(
                False, f"{name} = {values[k]:.4g} {unit} > {bound:g} at t = {t[k]:.3f} s", covered=True
            )
    return StrictResult(True, "", covered=True)


def strict(t, e_p, e_yaw, speed, protocol: Protocol) -> bool:
    """Strict, eq. (8), as a bare bool (see :func:`strict_check` for the reason)."""
    return strict_check(t, e_p, e_yaw, speed, protocol).passed


def held_runs(t: np.ndarray, ok: np.ndarray, max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Start and end indices of maximal runs of ``ok`` samples without a data gap."""
    n = t.shape[0]
    if n == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    link = ok[:-1] & ok[1:] & (np.diff(t) <= max_gap_s + _TIME_EPS_S)
    linked_prev = np.concatenate(([False], link))
    linked_next = np.concatenate((link, [False]))
    starts = np.flatnonzero(ok & ~linked_prev)
    ends = np.flatnonzero(ok & ~linked_next)
    return starts, ends


def grace_check(t, e_p, e_yaw, protocol: Protocol) -> GraceResult:
    """Grace, eq. (9): the earliest T_g with every sample in [T_g, T_g + T_d] inside the tube."""
    t, e_p, e_yaw = _as_arrays(t, e_p, e_yaw)
    spec = protocol.grace
    inside = (e_p <= spec.r_p_m) & (e_yaw <= spec.r_yaw_rad)
    if not inside.any():
        return GraceResult(False, None, f"never inside the tube (R_p {spec.r_p_m:g} m, R_yaw {spec.r_yaw_rad:g} rad)")
    starts, ends = held_runs(t, inside, protocol.max_sample_gap_s)
    held = t[ends] - t[starts]
    long_enough = np.flatnonzero(held >= spec.dwell_s - _TIME_EPS_S)
    if long_enough.size == 0:
        return GraceResult(
            False, None, f"tube held at most {held.max():.3f} s, dwell T_d is {spec.dwell_s:g} s"
        )
    return GraceResult(True, float(t[starts[long_enough[0]]]), "")


def grace(t, e_p, e_yaw, protocol: Protocol) -> tuple[bool, float | None]:
    """Grace, eq. (9): (passed, T_g in s since segment start, or None)."""
    r = grace_check(t, e_p, e_yaw, protocol)
    return r.passed, r.t_g_s


def failure_label(t, e_p, e_yaw, speed, protocol: Protocol, strict_result: StrictResult | None = None) -> str | None:
    """Why a segment failed Strict (None if it passed). The tube is Grace's (R_p, R_yaw).

    - "window not covered": the data does not cover [T1, T2]; nothing can be said.
    - "never reached": never inside the tube.
    - "re-separation after arrival": inside the tube, then outside it again.
    - "late settling": stayed in the tube, and the Strict bounds did hold for a
      stretch as long as the Strict window, but it began after T1.
    - "never settled": stayed in the tube, but no such stretch began after T1.
    """
    t, e_p, e_yaw, speed = _as_arrays(t, e_p, e_yaw, speed)
    if strict_result is None:
        strict_result = strict_check(t, e_p, e_yaw, speed, protocol)
    if strict_result.passed:
        return None
    if not strict_result.covered:
        return NOT_COVERED
    g = protocol.grace
    inside = (e_p <= g.r_p_m) & (e_yaw <= g.r_yaw_rad)
    if not inside.any():
        return NEVER_REACHED
    first = int(np.argmax(inside))
    if not inside[first:].all():
        return RESEPARATION
    s = protocol.strict
    settled = (e_p <= s.eps_p_m) & (e_yaw <= s.eps_yaw_rad) & (speed <= s.eps_v_mps)
    starts, ends = held_runs(t, settled, protocol.max_sample_gap_s)
    long_enough = (t[ends] - t[starts]) >= (s.t2_s - s.t1_s) - _TIME_EPS_S
    if (long_enough & (t[starts] > s.t1_s)).any():
        return LATE_SETTLING
    return NEVER_SETTLED


def worst_label(labels: list[str | None]) -> str | None:
    """The most severe label of a trial's segments (order of FAILURE_LABELS)."""
    present = [lab for lab in labels if lab is not None]
    if not present:
        return None
    return min(present, key=FAILURE_LABELS.index)
