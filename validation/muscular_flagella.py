"""PyElastica's own case: the muscular flagellum of its `examples/MuscularFlagella/` (Zhang et
al., Nat. Commun. 2019), against that example's reference data and against PyElastica itself.

Three references, one trajectory: the body's middle node (node 9 of 19), the point PyElastica's
example plots against the original C++ Elastica's file `data/Flagella.txt` (`com_x_m`,
`com_y_m` in the table, as the example names it; on the straight starting body it is also the
centroid of the nodes, not the mass centre, which the 20 um head pulls towards itself):

- `cpp`: the C++ Elastica's trajectory shipped with the example (t, x, y every 0.02 s, 6.5 s);
- `pyelastica`: PyElastica 1.0 running the example at its 5e-8 s step, stored once
  (validation/references/data/, with its wall time; the run may stop short of 6.5 s, and the
  stored file says how far it got);
- `taichi_rods`: the same model here (validation/flagellum_model.py), position Verlet at our
  stable step over the whole 6.5 s (timed), and at the example's step over a window.

Bars (issue 30): the trajectory within 2% of PyElastica's (RMS of the difference of the
displacements over the window both ran, relative to PyElastica's net displacement along the
body axis over that window); the net displacement at 6.5 s within 5% of the C++ data's; the
whole 6.5 s run at least 10 times faster than PyElastica's (`speedup_over_pyelastica`, the
ratio of PyElastica's time for 6.5 s, single-threaded, to ours, one thread).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.solver.simulator import Simulator
from taichi_rods_validation import flagellum_model as F
from taichi_rods_validation.case import Case, Measured, per_profile, used_input
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import at_least_check

DATA = Path(__file__).parent / "references" / "data"
CPP_FILE = DATA / "Flagella.txt"
PYELASTICA_FILE = DATA / "pyelastica-muscular-flagella.csv"
PYELASTICA_META = DATA / "pyelastica-muscular-flagella.json"
RECORD_S = 0.02  # the C++ file's and the stored PyElastica run's sampling
STEADY_FROM_S = 1.0  # the swimming velocity is fitted from here on
HARMONICS = 4  # of the contraction's 3.6 Hz, fitted with the velocity
TRAJECTORY_BAR = 0.02
NET_DISPLACEMENT_BAR = 0.05
SPEEDUP_BAR = 10.0


def load_cpp() -> pd.DataFrame:
    """The C++ Elastica's trajectory: time_s, com_x_m, com_y_m (the file is in s and mm)."""
    t, x, y = np.loadtxt(CPP_FILE, unpack=True)
    return pd.DataFrame({"time_s": t, "com_x_m": x * 1e-3, "com_y_m": y * 1e-3})


def load_pyelastica() -> tuple[pd.DataFrame, dict]:
    """The stored PyElastica run (time_s, com_x_m, com_y_m of the middle node) and its record."""
    df = pd.read_csv(PYELASTICA_FILE)
    meta = json.loads(PYELASTICA_META.read_text())
    return df[["time_s", "mid_x_m", "mid_y_m"]].rename(columns={"mid_x_m": "com_x_m", "mid_y_m": "com_y_m"}), meta


def record_step(dt_s: float) -> float:
    """The largest step at or below dt_s that fits a whole number of times into RECORD_S."""
    return RECORD_S / math.ceil(RECORD_S / dt_s - 1e-9)


def run_ours(duration_s: float, dt_s: float, progress, lo: float, hi: float, note: str) -> SimpleNamespace:
    """One Verlet run of the flagellum, recorded every RECORD_S, timed after its kernel compiled
    (one system, one thread)."""
    model = F.flagellum_model(duration_s)
    t0 = time.perf_counter()
    Simulator(model, dt_s, parts=1).run(n_steps=1)
    compile_s = time.perf_counter() - t0
    sim = Simulator(model, dt_s, parts=1)
    every = int(round(RECORD_S / dt_s))
    t0 = time.perf_counter()
    rec = sim.run(n_steps=every * int(round(duration_s / RECORD_S)), record_every=every,
                  progress=lambda f, _t: progress(lo + (hi - lo) * f, note))
    wall = time.perf_counter() - t0
    if rec.interrupted:
        raise KeyboardInterrupt
    x0 = model.positions[0, F.MID_NODE]
    times = np.concatenate([[0.0], rec.times_s])
    mid = np.concatenate([[x0], rec.positions_m[0, :, F.MID_NODE]])
    return SimpleNamespace(dt_s=dt_s, duration_s=duration_s, wall_s=wall, compile_s=compile_s,
                           stable_dt_s=sim.stable_dt_s, steps=every * int(round(duration_s / RECORD_S)),
                           frame=pd.DataFrame({"time_s": times, "com_x_m": mid[:, 0], "com_y_m": mid[:, 1]}))


def simulate(settings, progress):
    """Ours at the stable step over the whole run (timed), then at the example's step over a window."""
    estimate = Simulator(F.flagellum_model(settings["duration_s"]), F.PEER_TIME_STEP_S).stable_dt_s
    dt = record_step(settings["dt_s"] or estimate)
    stable = run_ours(settings["duration_s"], dt, progress, 0.0, 0.6, f"Verlet, dt = {dt:.3g} s")
    peer = run_ours(settings["peer_step_window_s"], F.PEER_TIME_STEP_S, progress, 0.6, 1.0,
                    f"Verlet, dt = {F.PEER_TIME_STEP_S:.3g} s")
    return SimpleNamespace(stable=stable, peer=peer, estimate_s=estimate)


# -- measures --------------------------------------------------------------------------------------
def displacement(df: pd.DataFrame) -> np.ndarray:
    """(n, 2) displacement of the tracked point from its start, m."""
    xy = df[["com_x_m", "com_y_m"]].to_numpy()
    return xy - xy[0]


def relative_rms(ours: pd.DataFrame, ref: pd.DataFrame) -> tuple[float, float, float]:
    """(RMS of |d_ours - d_ref| over the reference's samples both cover, the reference's net
    displacement along x over them, their ratio); d the displacements from the start."""
    end = min(ours["time_s"].iloc[-1], ref["time_s"].iloc[-1]) + 1e-9
    r = ref[ref["time_s"] <= end]
    d_ref = displacement(r)
    d_our = displacement(ours)
    d_our = np.stack([np.interp(r["time_s"], ours["time_s"], d_our[:, k]) for k in range(2)], axis=1)
    rms = float(np.sqrt(np.mean(np.sum((d_our - d_ref) ** 2, axis=1))))
    net = float(abs(d_ref[-1, 0]))
    return rms, net, rms / net


def net_displacement_at(df: pd.DataFrame, t_s: float) -> tuple[float, float]:
    """(x, y) displacement from the start at time t_s (interpolated), m."""
    d = displacement(df)
    return float(np.interp(t_s, df["time_s"], d[:, 0])), float(np.interp(t_s, df["time_s"], d[:, 1]))


def swimming_velocity(df: pd.DataFrame) -> float:
    """Mean velocity along x over the steady part (t >= STEADY_FROM_S): least squares of a line plus
    the first HARMONICS harmonics of the contraction (3.6 Hz); nan where the run ends before a
    whole contraction period of steady swimming."""
    g = df[df["time_s"] >= STEADY_FROM_S - 1e-9]
    period = 1.0 / (2.0 * F.MUSCLE_FREQUENCY_HZ)
    if len(g) < 4 or g["time_s"].iloc[-1] - g["time_s"].iloc[0] < period:
        return float("nan")
    t = g["time_s"].to_numpy()
    w = 2.0 * math.pi / period
    cols = [np.ones_like(t), t] + [f(k * w * t) for k in range(1, HARMONICS + 1) for f in (np.sin, np.cos)]
    coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), g["com_x_m"].to_numpy(), rcond=None)
    return float(coef[1])


def measure(settings, sim) -> Measured:
    cpp = load_cpp()
    pye, meta = load_pyelastica()
    stable, peer = sim.stable, sim.peer
    runs = [("cpp", "C++ Elastica (the example's data/Flagella.txt)", float("nan"), cpp),
            ("pyelastica", f"PyElastica {meta['version']}, position Verlet", meta["time_step_s"], pye),
            ("taichi_rods", "position Verlet, stable step", stable.dt_s, stable.frame),
            ("taichi_rods", "position Verlet, the example's step", peer.dt_s, peer.frame)]
    # each run's step is in the summary table: the C++ data has none, and the case's own table has
    # a value in every cell
    table = pd.concat([df.assign(source=src, run=label) for src, label, _, df in runs], ignore_index=True)
    table = table[["time_s", "com_x_m", "com_y_m", "source", "run"]]

    # PyElastica's time for the whole run: its CPU time (one thread, so its wall time on an idle
    # core) per simulated second, times the run's length
    pye_s_per_sim_s = meta["cpu_time_s"] / meta["time_reached_s"]
    pye_full_s = pye_s_per_sim_s * F.FINAL_TIME_S
    ours_full_s = stable.wall_s * F.FINAL_TIME_S / stable.duration_s

    final = F.FINAL_TIME_S
    cpp_net = net_displacement_at(cpp, final)
    rows = []
    for src, label, dt, df in runs:
        end = float(df["time_s"].iloc[-1])
        rms_p = relative_rms(df, pye) if src != "pyelastica" else (0.0, float("nan"), 0.0)
        rms_c = relative_rms(df, cpp)
        net = net_displacement_at(df, min(end, final))
        cpp_then = net_displacement_at(cpp, min(end, final))
        wall = {"cpp": float("nan"), "pyelastica": meta["wall_time_s"]}.get(
            src, stable.wall_s if df is stable.frame else peer.wall_s)
        rows.append({"source": src, "run": label, "dt_s": dt, "time_reached_s": end,
                     "net_x_m": net[0], "net_y_m": net[1], "cpp_net_x_m_then": cpp_then[0],
                     "net_x_vs_cpp": net[0] / cpp_then[0] - 1.0,
                     "velocity_m_per_s": swimming_velocity(df),
                     "rms_vs_pyelastica_m": rms_p[0], "rms_vs_pyelastica_rel": rms_p[2],
                     "rms_vs_cpp_m": rms_c[0], "rms_vs_cpp_rel": rms_c[2], "wall_time_s": wall})
    summary = pd.DataFrame(rows)
    return Measured(table, {"muscular-flagella-summary": summary}, sim=sim, meta=meta, summary=summary,
                    cpp_net=cpp_net, pye_full_s=pye_full_s, pye_s_per_sim_s=pye_s_per_sim_s,
                    ours_full_s=ours_full_s, stable=stable, peer=peer,
                    vs_pye=relative_rms(stable.frame, pye), vs_cpp=relative_rms(stable.frame, cpp),
                    pye_vs_cpp=relative_rms(pye, cpp), steps_apart=relative_rms(peer.frame, stable.frame),
                    peer_vs_pye=relative_rms(peer.frame, pye),
                    net=net_displacement_at(stable.frame, final))


def checks(settings, m: Measured) -> list[Check]:
    window = min(m.stable.duration_s, m.meta["time_reached_s"])
    out = [
        Check("trajectory_vs_pyelastica", f"RMS of the middle node's displacement minus PyElastica's over the "
              f"{window:g} s both ran, relative to PyElastica's net displacement along x over them", "1",
              "PyElastica 1.0 running the same example (stored run)", None, m.vs_pye[2], TRAJECTORY_BAR,
              rel_error=m.vs_pye[2]),
        Check("net_displacement_vs_cpp", f"net displacement of the middle node along x at {F.FINAL_TIME_S:g} s", "m",
              "C++ Elastica, the example's data/Flagella.txt", m.cpp_net[0], m.net[0], NET_DISPLACEMENT_BAR),
        at_least_check("speedup_over_pyelastica", f"PyElastica's time for the whole {F.FINAL_TIME_S:g} s over ours",
                       "PyElastica 1.0, the example's step, one thread, this machine", None,
                       m.pye_full_s / m.ours_full_s, SPEEDUP_BAR),
    ]
    return out


def _um(x: float) -> str:
    """A length in m for a note: in um, or in nm below 0.1 um."""
    return f"{x * 1e9:.3g} nm" if abs(x) < 1e-7 else f"{x * 1e6:.2f} um"


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    meta, st, pe = m.meta, m.stable, m.peer
    s = m.summary.set_index("run")
    pye_row = s.loc[f"PyElastica {meta['version']}, position Verlet"]
    cpp_v = s.loc["C++ Elastica (the example's data/Flagella.txt)", "velocity_m_per_s"]
    reached = meta["time_reached_s"]
    out = [
        f"Ours: position Verlet at dt = {st.dt_s:.4g} s (stable estimate {m.sim.estimate_s:.4g} s) over "
        f"{st.duration_s:g} s, {st.steps} steps in {st.wall_s:.1f} s (one thread; kernel compile and first launch "
        f"{st.compile_s:.1f} s, not counted); at the example's dt = {pe.dt_s:.3g} s over {pe.duration_s:g} s in "
        f"{pe.wall_s:.1f} s.",
        f"PyElastica {meta['version']} at dt = {meta['time_step_s']:.3g} s: stored run "
        + (f"of the whole {meta['final_time_s']:g} s" if meta["complete"] else
           f"stopped at {reached:g} s of {meta['final_time_s']:g} s ({meta['steps_taken']} steps)")
        + f", {meta['cpu_time_s']:.0f} s of CPU time ({meta['wall_time_s']:.0f} s wall on the shared machine), "
        f"{m.pye_s_per_sim_s:.0f} s per simulated second; the whole {F.FINAL_TIME_S:g} s: "
        + ("" if meta["complete"] else "extrapolated to ") + f"{m.pye_full_s:.0f} s against our {m.ours_full_s:.1f} s, "
        f"{m.pye_full_s / m.ours_full_s:.1f}x.",
        f"Trajectory against PyElastica over {min(st.duration_s, reached):g} s: RMS {_um(m.vs_pye[0])}, "
        f"{m.vs_pye[2]:.2e} of its net displacement {_um(m.vs_pye[1])}; at the example's step "
        f"{m.peer_vs_pye[2]:.2e} (over {min(pe.duration_s, reached):g} s); our two steps apart by "
        f"{m.steps_apart[2]:.2e} over {pe.duration_s:g} s.",
        f"Net displacement at {F.FINAL_TIME_S:g} s along x: ours {_um(m.net[0])}, C++ {_um(m.cpp_net[0])} "
        f"({m.net[0] / m.cpp_net[0] - 1:+.2%}); across (y): ours {_um(m.net[1])}, C++ {_um(m.cpp_net[1])}.",
        f"PyElastica against the C++ data at {pye_row['time_reached_s']:g} s: x displacement "
        f"{_um(pye_row['net_x_m'])} against {_um(pye_row['cpp_net_x_m_then'])} ({pye_row['net_x_vs_cpp']:+.2%}); "
        f"trajectory RMS {m.pye_vs_cpp[2]:.2%} of the C++ net displacement over that window; ours against C++ over "
        f"the whole run: RMS {m.vs_cpp[2]:.2%}.",
        f"Swimming velocity along x from {STEADY_FROM_S:g} s: ours "
        f"{s.loc['position Verlet, stable step', 'velocity_m_per_s'] * 1e6:.3f} um/s, C++ {cpp_v * 1e6:.3f} um/s"
        + ("" if not math.isfinite(pye_row["velocity_m_per_s"]) else
           f", PyElastica {pye_row['velocity_m_per_s'] * 1e6:.3f} um/s (to {reached:g} s)") + ".",
        "The tracked point is the body's middle node (node 9 of 19), as PyElastica's example compares it with "
        "the C++ file; the model's differences from the example are in docs/validation-notes.md.",
    ]
    return out


def inputs(settings, m: Measured) -> dict[str, dict]:
    return {"time_step": used_input(m.stable.dt_s, "s"),
            "peer_time_step": used_input(F.PEER_TIME_STEP_S, "s"),
            "duration": used_input(m.stable.duration_s, "s"),
            "body_elements": used_input(F.N_BODY, "1"),
            "head_elements": used_input(F.N_HEAD, "1"),
            "body_length": used_input(F.BODY_LENGTH_M, "m"),
            "head_radius": used_input(F.HEAD_RADIUS_M, "m"),
            "tail_radius": used_input(F.TAIL_RADIUS_M, "m"),
            "tail_reference_radius": used_input(F.REFERENCE_RADIUS_M, "m"),
            "body_youngs_modulus": used_input(F.BODY_YOUNGS_MODULUS_PA, "Pa"),
            "anchor_stiffness": used_input(F.ANCHOR_STIFFNESS_N_PER_M, "N/m"),
            "muscle_amplitude": used_input(F.MUSCLE_AMPLITUDE_N, "N"),
            "muscle_frequency": used_input(F.MUSCLE_FREQUENCY_HZ, "Hz"),
            "viscosity": used_input(F.VISCOSITY_PA_S, "Pa s")}


CASE = Case(
    name="muscular-flagella",
    settings=per_profile(fast={"duration_s": F.FINAL_TIME_S, "dt_s": None, "peer_step_window_s": 0.5},
                         paper={"duration_s": F.FINAL_TIME_S, "dt_s": None, "peer_step_window_s": F.FINAL_TIME_S}),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("time_s", "com_x_m", "com_y_m", "source"))
