"""Run one or many swimmer designs (one batch, one kernel launch per chunk) and measure them.

Designs in one batch must share the model, tail count, element counts and contraction
frequency (their lengths, thicknesses, forces, angles may differ). The time step is the
smallest member's (run.dt_s, or 0.9 x the stable estimate), shortened slightly so that whole
contraction periods fall on records. A run can write a checkpoint (atomically, every
`checkpoint_every_s` of wall time) and resume from it; Ctrl-C stops at the end of the current
chunk and returns what was computed.
"""
from __future__ import annotations

import hashlib
import io
import math
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..model import geometry
from . import metrics
from ..io.atomic import write_atomic
from ..checks import positive
from ..errors import InputError, InstabilityError
from ..runtime.interrupts import DeferredInterrupt
from ..runtime.memory import available_bytes, gib
from ..solver.simulator import Simulator, check_step_count
from ..solver.stability import stable_dt
from ..model.state import State
from .build import SwimmerLayout, build, leg_compliance
from .design import SwimmerDesign, check_field
from ..model.system import Model
from ..model.layouts import ELEMENT

# fields that must agree across a batch (they fix the arrays' shapes or the record clock)
SHARED_FIELDS = ("swimmer_model", "swimmer_tail_count", "tail_elements", "legs_elements", "head_elements",
                 "muscle_rods", "muscle_elements", "muscle_frequency_hz", "run_records_per_period", "run_integrator",
                 "run_implicit_steps_per_period")
# fields a batch runs at its members' extreme of (the longest duration, the smallest step): split
# on them too, so that every point runs the duration and the step it asks for
RUN_FIELDS = ("run_duration_s", "run_dt_s")
# copies of the records a run may hold at once: as kept, joined for a checkpoint or the results,
# and the checkpoint's buffer
RECORD_COPIES = 3


def design_time_step(d: SwimmerDesign) -> float:
    """The time step d runs at in a batch of its own, in s: run.dt_s, or (Verlet) 0.9 x its
    stable estimate, (implicit) a contraction period / run.implicit_steps_per_period (before the
    record clock shortens it slightly)."""
    if d.run_dt_s > 0:
        return d.run_dt_s
    if d.run_integrator == "implicit":
        return 1.0 / (d.muscle_frequency_hz * d.run_implicit_steps_per_period)
    return 0.9 * stable_dt(Model.stack([build(d)[0]]))

@dataclass
class SwimmerRun:
    """One design's run: records of the parts that matter and the measured summary (SI)."""

    design: SwimmerDesign
    times_s: np.ndarray
    head_m: np.ndarray                 # (R, 3) head centre
    tail_tips_m: np.ndarray            # (R, tails, 3)
    tail_force_n: np.ndarray           # (R, tails, 3) fluid force on each tail (S8)
    body_forward: np.ndarray           # (R, 3) unit body axis, head first
    leg_deflection_m: np.ndarray | None  # (R,) full model only
    final_positions_m: np.ndarray      # (N, 3) every node at the end, for pictures
    rod_slices: dict[str, slice]
    summary: dict = field(default_factory=dict)
    positions_m: np.ndarray | None = None  # (R, N, 3) every node at every record (stroke.py's pictures)


def tail_properties(d: SwimmerDesign) -> dict:
    """Sperm number (S10, omega = 2 pi f), zeta_perp (S8) and E I of the tail."""
    radius, _ = geometry.rectangular_beam_to_rod(d.tail_width_m, d.tail_thickness_m, d.material_pdms_youngs_modulus_pa)
    ei = geometry.beam_bending_stiffness(d.tail_width_m, d.tail_thickness_m, d.material_pdms_youngs_modulus_pa)
    zeta = geometry.slender_body_perpendicular_drag(d.fluid_viscosity_pa_s, d.tail_length_m, radius)
    sp = geometry.sperm_number(d.tail_length_m, ei, zeta, d.muscle_frequency_hz)
    return {"sperm_number": sp, "zeta_perp_n_s_per_m2": zeta, "bending_stiffness_n_m2": ei, "radius_m": radius}


def check_runnable(d: SwimmerDesign) -> None:
    """Refuse, before anything is built, a design whose fields are each in range but whose tail
    is too short for slender body theory at its thickness and width."""
    try:
        tail_properties(d)
    except InputError as exc:
        raise InputError(f"tail.length_m: {d.tail_length_m:.3g} m is too short for slender body theory at "
                         f"this tail.thickness_m and tail.width_m ({exc})") from None


def batch_key(d: SwimmerDesign) -> tuple:
    """The SHARED_FIELDS and RUN_FIELDS of a design: designs with equal keys share one batch and
    each runs exactly its own duration and step."""
    return tuple(getattr(d, name) for name in SHARED_FIELDS + RUN_FIELDS)


def check_record_memory(n_records: int, batch: int, n_nodes: int, state_bytes: int,
                        available: int | None) -> int:
    """Refuse, before anything compiles, records (positions and velocities of every node,
    RECORD_COPIES copies) and state that do not fit in the memory available; returns the
    estimate in bytes."""
    need = RECORD_COPIES * 2 * 8 * 3 * n_records * batch * n_nodes + state_bytes
    if available is not None and need > available:
        raise InputError(f"run.duration_s, run.records_per_period: {n_records:,} records of {batch} system(s) x "
                         f"{n_nodes} nodes need about {gib(need)} of memory, more than the {gib(available)} "
                         "available; shorten run.duration_s (or --duration) or lower run.records_per_period")
    return need


def design_key(designs: list[SwimmerDesign]) -> str:
    """A hash of the designs, to tie a checkpoint to the batch it belongs to."""
    return hashlib.sha256("\n#--\n".join(d.to_toml() for d in designs).encode()).hexdigest()[:16]


class SwimmerBatch:
    """Build, advance and measure a batch of swimmer designs."""

    def __init__(self, designs: list[SwimmerDesign] | SwimmerDesign, *, duration_s: float | None = None,
                 arch: str = "cpu", threads: int | None = None):
        if isinstance(designs, SwimmerDesign):
            designs = [designs]
        if not designs:
            raise InputError("designs: need at least one design")
        for i, d in enumerate(designs):
            for name in SHARED_FIELDS:
                if getattr(d, name) != getattr(designs[0], name):
                    raise InputError(f"designs[{i}].{name}: {getattr(d, name)!r} differs from designs[0]'s "
                                     f"{getattr(designs[0], name)!r}; these must agree within one batch")
        for d in designs:
            check_runnable(d)
        self.designs = list(designs)
        built = [build(d) for d in designs]
        self.layout: SwimmerLayout = built[0][1]
        self.model = Model.stack([s for s, _ in built])
        d0 = designs[0]
        self.period_s = 1.0 / d0.muscle_frequency_hz
        self.duration_s = float(max(d.run_duration_s for d in designs) if duration_s is None
                                else check_field("run.duration_s", duration_s, label="duration_s"))
        requested = min((d.run_dt_s for d in designs if d.run_dt_s > 0), default=0.0)
        self.stable_dt_s = stable_dt(self.model)
        self.integrator = d0.run_integrator
        if self.integrator == "implicit":
            dt0 = requested if requested > 0 else self.period_s / d0.run_implicit_steps_per_period
        else:
            if requested > self.stable_dt_s:
                raise InputError(f"run.dt_s: {requested:.3g} s exceeds the stable time step estimate "
                                 f"{self.stable_dt_s:.3g} s of this design; use run.dt_s <= {self.stable_dt_s:.3g} s "
                                 "or 0 (automatic), or run.integrator = \"implicit\"")
            dt0 = requested if requested > 0 else 0.9 * self.stable_dt_s
        check_step_count(self.duration_s / dt0, f"run.duration_s / run.dt_s ({self.duration_s:.4g} s / {dt0:.3g} s)")
        # a run shorter than one record interval records once, at its end
        per_record = min(self.period_s / d0.run_records_per_period, self.duration_s)
        self.record_every = max(1, math.ceil(per_record / dt0))
        self.dt_s = per_record / self.record_every
        self.n_steps = max(1, round(self.duration_s / self.dt_s / self.record_every)) * self.record_every
        m = self.model
        self.memory_estimate_bytes = check_record_memory(
            self.n_steps // self.record_every, m.batch, m.n_nodes,
            sum(np.asarray(a).nbytes for a in m.state().to_arrays().values()), available_bytes())
        self.checkpoint_error: OSError | None = None  # why a checkpoint could not be written, if so
        self.checkpoint_time_s: float | None = None  # the simulated time of the last checkpoint written
        self.sim = Simulator(self.model, self.dt_s, arch=arch, threads=threads, integrator=self.integrator)
        self._times: list[np.ndarray] = []
        self._x: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self.interrupted = False
        self.instability: dict | None = None  # where and when the run went unstable, if it did
        self.wall_s = 0.0

    # -- running --------------------------------------------------------------------------------
    @property
    def steps_done(self) -> int:
        return self.sim.state.step

    def run(self, progress: Callable[[float, float], None] | None = None, checkpoint: str | Path | None = None,
            checkpoint_every_s: float = 60.0, final_checkpoint: bool = True) -> bool:
        """Advance to duration_s. Returns False if interrupted (what was computed is kept).

        A checkpoint is written every checkpoint_every_s of wall time and at the end (unless
        final_checkpoint is False: the caller stages it with its other files); one that cannot be
        written (a full disk, a file size limit) is kept in `checkpoint_error`, and the run goes on
        without more. An
        instability raises InstabilityError after keeping the records made before it (results()
        then measures those, and `instability` says where and when); no checkpoint is written
        from the unstable state."""
        checkpoint_every_s = positive("checkpoint_every_s", checkpoint_every_s, unit="s")
        last_ck = time.perf_counter()
        wall0 = time.perf_counter()
        # Ctrl-C between the simulator's launches (bookkeeping, checkpoints) is deferred here too
        with DeferredInterrupt() as stop:
            while self.sim.state.step < self.n_steps and not stop.requested:
                todo = self.n_steps - self.sim.state.step
                limit = None if checkpoint is None else max(0.0, checkpoint_every_s - (time.perf_counter() - last_ck))
                try:
                    rec = self.sim.run(n_steps=todo, record_every=self.record_every,
                                       record_offset=self.sim.state.step % self.record_every, wall_limit_s=limit,
                                       progress=None if progress is None else
                                       (lambda f, t, done=self.sim.state.step, n=todo: progress((done + f * n) / self.n_steps, t)))
                except InstabilityError as exc:
                    self._keep(exc.records)
                    self.instability = {"system": exc.system, "rod": exc.rod, "node_in_rod": exc.node,
                                        "step": exc.step, "time_s": exc.time_s, "dt_s": self.dt_s,
                                        "stable_dt_estimate_s": exc.stable_dt_s, "message": str(exc)}
                    self.wall_s += time.perf_counter() - wall0
                    raise
                self._keep(rec)
                if rec.interrupted:
                    stop.requested = True
                    break
                if checkpoint is not None and time.perf_counter() - last_ck >= checkpoint_every_s:
                    self._try_checkpoint(checkpoint)
                    last_ck = time.perf_counter()
            self.interrupted = stop.requested and self.sim.state.step < self.n_steps
            self.wall_s += time.perf_counter() - wall0
            if checkpoint is not None and final_checkpoint:
                self._try_checkpoint(checkpoint)
        return not self.interrupted

    def _try_checkpoint(self, path: str | Path) -> None:
        if self.checkpoint_error is None:
            try:
                self.save_checkpoint(path)
                self.checkpoint_time_s = float(self.sim.state.time_s)
            except OSError as exc:
                self.checkpoint_error = exc

    def _keep(self, rec) -> None:
        self._times.append(rec.times_s)
        self._x.append(rec.positions_m)
        self._v.append(rec.velocities_m_per_s)

    # -- checkpoints ----------------------------------------------------------------------------
    def write_checkpoint(self, fh) -> None:
        """The solver state and every record so far, as one .npz into the open file fh."""
        times, x, v = self._records()
        state = dict(key=np.array(design_key(self.designs)), dt_s=self.dt_s, **self.sim.state.to_arrays(),
                     times=times, rec_x=x, rec_v=v, wall_s=self.wall_s)
        buf = io.BytesIO()
        np.savez(buf, **state)
        fh.write(buf.getvalue())

    def save_checkpoint(self, path: str | Path) -> Path:
        """write_checkpoint into path, atomically."""
        return write_atomic(path, self.write_checkpoint)

    def load_checkpoint(self, path: str | Path) -> None:
        """Continue from a checkpoint of the same designs and time step."""
        path = Path(path)
        if not path.exists():
            raise InputError(f"{path}: checkpoint not found")
        unreadable = (OSError, ValueError, EOFError, zipfile.BadZipFile)  # truncated, garbage, not an .npz
        try:
            ck = dict(np.load(path, allow_pickle=False))
        except unreadable as exc:
            raise InputError(f"{path}: not a readable checkpoint ({type(exc).__name__}); delete it, or run "
                             "without --resume to start again") from None
        missing = [k for k in ("key", "dt_s", "step", "time_s", "x", "v", "q", "w", "times", "rec_x", "rec_v", "wall_s")
                   if k not in ck]
        if missing:
            raise InputError(f"{path}: not a complete checkpoint (no {', '.join(missing)}); delete it, or run "
                             "without --resume to start again")
        if str(ck["key"]) != design_key(self.designs):
            raise InputError(f"{path}: checkpoint belongs to different designs")
        if not math.isclose(float(ck["dt_s"]), self.dt_s, rel_tol=1e-12):
            raise InputError(f"{path}: checkpoint dt {float(ck['dt_s']):.6g} s differs from this run's "
                             f"{self.dt_s:.6g} s")
        step = int(ck["step"])
        if not 0 <= step <= self.n_steps:
            raise InputError(f"run.duration_s / --duration: {self.n_steps * self.dt_s:.4g} s is shorter than the {float(ck['time_s']):.4g} s "
                             f"the checkpoint {path} holds; give at least that, or start again without resuming")
        shape = (self.model.batch, np.shape(ck["times"])[0], self.model.n_nodes, 3)
        if np.ndim(ck["times"]) != 1 or any(np.shape(ck[k]) != shape for k in ("rec_x", "rec_v")):
            raise InputError(f"{path}: the checkpoint's records do not fit this design (expected {shape})")
        self.sim.load_state(State.from_arrays(ck, self.sim.state, f"{path}: checkpoint"))
        self.wall_s = float(ck["wall_s"])
        self._times = [ck["times"]]
        self._x = [ck["rec_x"]]
        self._v = [ck["rec_v"]]

    def _records(self):
        m = self.model
        if not self._times:
            return np.zeros(0), np.zeros((m.batch, 0, m.n_nodes, 3)), np.zeros((m.batch, 0, m.n_nodes, 3))
        return (np.concatenate(self._times), np.concatenate(self._x, axis=1), np.concatenate(self._v, axis=1))

    # -- measuring ------------------------------------------------------------------------------
    def results(self) -> list[SwimmerRun]:
        """Per design: the records that matter and the summary of Fig. S8-style measurements."""
        times, x, v = self._records()
        m, lay = self.model, self.layout
        slices = {name: m.rod_nodes(name) for name in m.rod_names}
        head = slices["head"]
        centre = head.start + lay.head_centre_node
        tails = [slices[m.rod_names[t]] for t in lay.tails]
        out = []
        for b, d in enumerate(self.designs):
            props = tail_properties(d)
            forward, across = metrics.body_axes(x[b, :, head.start], x[b, :, head.stop - 1]) if times.size else (
                np.zeros((0, 3)), np.zeros((0, 3)))
            force = np.stack([metrics.tail_fluid_force(x[b], v[b], sl, m.element_params[b, m.rod_elements(t), ELEMENT.zeta])
                              for sl, t in zip(tails, lay.tails)], axis=1) if times.size else np.zeros((0, len(tails), 3))
            deflection = None
            if lay.legs and times.size:
                tips = np.stack([x[b, :, slices[m.rod_names[g]].stop - 1] for g in lay.legs], axis=1)
                rest_tips = [m.positions[b, slices[m.rod_names[g]].stop - 1] for g in lay.legs]
                deflection = metrics.leg_deflection(tips, float(np.linalg.norm((rest_tips[0] - rest_tips[1])[:2])))
            run = SwimmerRun(d, times, x[b, :, centre], np.stack([x[b, :, sl.stop - 1] for sl in tails], axis=1),
                             force, forward, deflection, self._final_positions(b, x), slices, positions_m=x[b])
            run.summary = self._summary(run, props)
            out.append(run)
        return out

    def _final_positions(self, b: int, x: np.ndarray) -> np.ndarray:
        """Every node now, or at the last record if the state is no longer finite (an instability)."""
        if np.all(np.isfinite(self.sim.state.x[b])) or not x.shape[1]:
            return self.sim.state.x[b].copy()
        return x[b, -1].copy()

    def _summary(self, run: SwimmerRun, props: dict) -> dict:
        d = run.design
        start = d.run_steady_start_periods * self.period_s
        s = {"model": d.swimmer_model, "tail_count": d.swimmer_tail_count, "tail_length_m": d.tail_length_m,
             "tail_thickness_m": d.tail_thickness_m, "sperm_number": props["sperm_number"],
             "zeta_perp_n_s_per_m2": props["zeta_perp_n_s_per_m2"], "dt_s": self.dt_s,
             "stable_dt_estimate_s": self.stable_dt_s, **self.sim.integrator_summary(),
             "steps": int(self.sim.state.step),
             "simulated_time_s": float(self.sim.state.time_s), "wall_time_s": self.wall_s,
             "interrupted": bool(self.interrupted), "unstable": self.instability is not None}
        if self.instability is not None:  # the records end before the bad step; so does the summary
            s["steps"] = int(self.instability["step"]) - 1
            s["simulated_time_s"] = s["steps"] * self.dt_s
            s["instability"] = dict(self.instability)
        try:
            s.update(metrics.swimming_velocity(run.times_s, run.head_m, self.period_s, start))
        except ValueError as exc:
            s["velocity_m_per_s"] = None
            s["velocity_note"] = str(exc)
        if run.leg_deflection_m is not None:
            try:
                s.update({f"leg_{k}": val for k, val in metrics.active_deflection(
                    run.times_s, run.leg_deflection_m, self.period_s, min(start, self.period_s)).items()})
                s["leg_deflection_amplitude_m"] = s["leg_peak_active_deflection_m"]
            except ValueError as exc:
                s["leg_deflection_amplitude_m"] = None
                s["leg_deflection_note"] = str(exc)
        elif d.swimmer_base_motion == "displacement":
            s["leg_deflection_amplitude_m"] = None  # no leg and no muscle: the base is displaced directly
        else:
            s["leg_deflection_amplitude_m"] = leg_compliance(d).deflection_m_per_n * d.muscle_peak_force_n
        s["base_motion"] = d.swimmer_base_motion if d.swimmer_model == "reduced" else "muscle (full model)"
        # the amplitude of the tail base's motion, Table S3's A in Re_f
        s["base_displacement_amplitude_m"] = (d.swimmer_drive_amplitude_m if d.swimmer_base_motion == "displacement"
                                              and d.swimmer_model == "reduced" else s["leg_deflection_amplitude_m"])
        amp = s["base_displacement_amplitude_m"]
        s["frequency_reynolds_number"] = None if amp is None else geometry.frequency_reynolds_number(
            d.fluid_density_kg_m3, amp, d.muscle_frequency_hz, d.tail_length_m, d.fluid_viscosity_pa_s)
        if run.times_s.size:
            s["head_lateral_amplitude_m"] = metrics.head_lateral_amplitude(run.times_s, run.head_m, self.period_s, start)
            s["head_yaw_amplitude_rad"] = metrics.head_yaw_amplitude(run.times_s, run.body_forward, self.period_s, start)
        return s
