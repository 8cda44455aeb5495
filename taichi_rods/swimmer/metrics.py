"""What the paper measures on a swimmer run, from recorded node positions and velocities (SI).

- swimming velocity: slope of a linear fit of the net distance travelled by the head centre vs
  time over the steady phase, sampled once per contraction period (at the same phase, so the
  within-period wobble does not bias the fit), as in Fig. S8;
- leg deflection (Fig. 3B): half the shortening of the distance between the two leg tips;
- head lateral swing: the head centre's excursion across its mean path within each period;
- head yaw: the swing of the body's heading within each period;
- thrust and lateral force: the slender-body force (S8) of the fluid on the tails, resolved
  along and across the body axis (the head's normal in the plane, pointing head first).
"""
from __future__ import annotations

import numpy as np


def whole_periods(times_s: np.ndarray, period_s: float, start_s: float) -> range:
    """Indices n of the period starts n T at or after start_s and within the records."""
    if not len(times_s):
        return range(0)
    n0 = int(np.ceil(start_s / period_s - 1e-9))
    n1 = int(np.floor(times_s[-1] / period_s + 1e-9))
    return range(n0, n1 + 1)


def stroboscopic(times_s: np.ndarray, period_s: float, start_s: float) -> np.ndarray:
    """Indices of the records nearest to whole periods at or after start_s."""
    idx = [int(np.argmin(np.abs(times_s - n * period_s))) for n in whole_periods(times_s, period_s, start_s)]
    return np.array(sorted(set(idx)), dtype=int)


def swimming_velocity(times_s: np.ndarray, head_m: np.ndarray, period_s: float, start_s: float) -> dict:
    """Net-distance and forward (along the initial heading -x) velocities in m/s.

    head_m: (R, 3) head-centre positions at times_s; the distance is measured from the first
    stroboscopic sample. Needs at least three whole periods after start_s.
    """
    idx = stroboscopic(times_s, period_s, start_s)
    if idx.size < 3:
        raise ValueError(f"run.duration_s: too short for a velocity fit; need at least 3 whole periods "
                         f"after {start_s:.3g} s, have {idx.size}")
    t = times_s[idx]
    p = head_m[idx] - head_m[idx[0]]
    distance = np.linalg.norm(p[:, :2], axis=1)
    forward = -p[:, 0]
    v_net = float(np.polyfit(t, distance, 1)[0])
    v_fwd = float(np.polyfit(t, forward, 1)[0])
    return {"velocity_m_per_s": v_net, "forward_velocity_m_per_s": v_fwd,
            "fit_start_s": float(t[0]), "fit_end_s": float(t[-1]), "fit_points": int(idx.size)}


def leg_deflection(tips_m: np.ndarray, rest_gap_m: float) -> np.ndarray:
    """(R,) deflection of each leg in m: half the shortening of the tip-to-tip distance."""
    gap = np.linalg.norm(tips_m[:, 0, :2] - tips_m[:, 1, :2], axis=1)
    return 0.5 * (rest_gap_m - gap)


def active_deflection(times_s: np.ndarray, deflection_m: np.ndarray, period_s: float, start_s: float) -> dict:
    """Peak active deflection per contraction: the peak in each period minus the rest level at
    the period's start (the troughs between pulses). Medians over the periods after start_s."""
    peaks, rests = [], []
    for n in whole_periods(times_s, period_s, start_s)[:-1]:  # each period that ends inside the records
        inside = (times_s >= n * period_s) & (times_s <= (n + 1) * period_s)
        if inside.sum() < 3:
            continue
        base = deflection_m[int(np.argmin(np.abs(times_s - n * period_s)))]
        rests.append(base)
        peaks.append(deflection_m[inside].max() - base)
    if not peaks:
        raise ValueError("run.duration_s: too short to see one whole contraction after the start-up")
    return {"peak_active_deflection_m": float(np.median(peaks)), "rest_deflection_m": float(np.median(rests)),
            "periods": len(peaks)}


def body_axes(head_first_m: np.ndarray, head_last_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, 3) unit forward axis (head first) and lateral axis from the head rod's end nodes."""
    across = head_last_m - head_first_m
    across[:, 2] = 0.0
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    forward = np.cross(np.array([0.0, 0.0, 1.0]), across)
    return forward, across


def head_lateral_amplitude(times_s: np.ndarray, head_m: np.ndarray, period_s: float, start_s: float) -> float:
    """Median over steady periods of half the peak-to-peak excursion of the head centre across
    the straight line through its positions at the period's start and end."""
    amps = []
    for n in whole_periods(times_s, period_s, start_s)[:-1]:  # each period that ends inside the records
        inside = np.nonzero((times_s >= n * period_s - 1e-12) & (times_s <= (n + 1) * period_s + 1e-12))[0]
        if inside.size < 4:
            continue
        p = head_m[inside, :2]
        chord = p[-1] - p[0]
        norm = np.linalg.norm(chord)
        normal = np.array([-chord[1], chord[0]]) / norm if norm > 0 else np.array([0.0, 1.0])
        across = (p - p[0]) @ normal
        amps.append(0.5 * (across.max() - across.min()))
    return float(np.median(amps)) if amps else float("nan")


def head_yaw_amplitude(times_s: np.ndarray, forward: np.ndarray, period_s: float, start_s: float) -> float:
    """Median over steady periods of half the peak-to-peak swing (rad) of the body's heading in
    the plane (the angle of the forward axis), about the straight line between its values at the
    period's start and end (so a steady turn is not counted as yaw)."""
    heading = np.unwrap(np.arctan2(forward[:, 1], forward[:, 0]))
    amps = []
    for n in whole_periods(times_s, period_s, start_s)[:-1]:
        inside = np.nonzero((times_s >= n * period_s - 1e-12) & (times_s <= (n + 1) * period_s + 1e-12))[0]
        if inside.size < 4:
            continue
        t, a = times_s[inside], heading[inside]
        trend = a[0] + (a[-1] - a[0]) * (t - t[0]) / (t[-1] - t[0])
        swing = a - trend
        amps.append(0.5 * (swing.max() - swing.min()))
    return float(np.median(amps)) if amps else float("nan")


def tail_fluid_force(positions_m: np.ndarray, velocities_m_per_s: np.ndarray, nodes: slice,
                     zeta_perp_n_s_m2) -> np.ndarray:
    """(R, 3) total slender-body force (Eq. S8) of the fluid on one tail, as the kernel applies it;
    zeta_perp_n_s_m2 is one value or one per element."""
    if np.ndim(zeta_perp_n_s_m2):
        zeta_perp_n_s_m2 = np.asarray(zeta_perp_n_s_m2, dtype=float).reshape(1, -1, 1)
    x = positions_m[:, nodes]
    v = velocities_m_per_s[:, nodes]
    d = np.diff(x, axis=1)
    length = np.linalg.norm(d, axis=2, keepdims=True)
    t = d / length
    ve = 0.5 * (v[:, 1:] + v[:, :-1])
    f = -zeta_perp_n_s_m2 * length * (ve - 0.5 * np.sum(ve * t, axis=2, keepdims=True) * t)
    return f.sum(axis=1)
