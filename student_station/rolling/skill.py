"""A compliant rolling skill (P2 §III-IV): one stroke as a discrete DMP of [x, y, f_z], learned
from the demonstrations, played back and forth, and corrected by the operator.

The stroke DMP's x-y come from the motion demonstration (P2 Fig. 6), its f_z dimension from the
force demonstration (Fig. 7); the reverse stroke is the same DMP with p₀ and p_g swapped (y is
scaled, x and f_z are not: their p_g ≈ p₀). The strokes are chained by P2 (12). The operator's
correction is the coupling term H of P2 (10) on f_z, learned by LWPR over the stroke's phase
while γ = 1 (P2 (11)); a corrected skill carries H baked (applied with γ = 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from student_station.correction import LWPR1D, HumanCoupling, LWPRConfig
from student_station.dmp import (
    DMPConfig,
    StrokeSequence,
    average_stroke,
    fit_forcing,
    scaled_dims,
    smooth_derivatives,
    split_strokes,
    strokes,
)
from student_station.rolling.reference import RollRef

# A field of H's LWPR takes about 40 (weighted) samples a stroke at 250 Hz (τ_s 2.4 s, 50
# fields): forgetting λ → 0.97 per update keeps about one stroke of the operator's corrections,
# so each stroke's correction is absorbed by the next (P2's iterative update of H); LWPR's
# usual 0.9995 would average forty strokes.
CORRECTION_LWPR = LWPRConfig(lambda_init=0.99, lambda_final=0.995)
SCALED = (False, True, False)  # x idle, y the stroke, f_z the force (held across the stroke)
FZ = 2  # the force dimension


@dataclass(frozen=True, eq=False)
class CompliantSkill:
    """Everything a rolling skill needs to be played: the stroke's DMP of [x (m), y (m),
    f_z (N)], its duration, its two ends, how many strokes, and its learned correction."""

    weights: np.ndarray  # (3, N) of P2 (7)
    tau_s: float  # the stroke's duration
    start: np.ndarray  # (3,) the forward stroke's start [x, y, f_z]
    end: np.ndarray  # (3,) its end
    strokes: int
    dmp: DMPConfig = field(default_factory=DMPConfig)
    correction: dict | None = None  # the LWPR state of Δ(x) (LWPR1D.state())
    h_baked: bool = False  # apply H with γ = 0 (a corrected skill)

    def with_force(self, weights_fz: np.ndarray, f0: float, f1: float) -> CompliantSkill:
        """This skill with the force dimension learned: its weights (N,), start and end."""
        w = self.weights.copy()
        w[FZ] = weights_fz
        s, e = self.start.copy(), self.end.copy()
        s[FZ], e[FZ] = f0, f1
        return replace(self, weights=w, start=s, end=e)


def learn_motion(
    t: np.ndarray, xy: np.ndarray, n_strokes: int, f_hold_n: float, dmp: DMPConfig
) -> CompliantSkill:
    """The stroke from a demonstration of back-and-forth strokes (t (T,), xy (T, 2) of the
    tool): cut at the reversals, averaged (backward strokes mirrored), fitted (P2 (7) by
    least squares). The force dimension holds ``f_hold_n`` until the force is learned."""
    found = split_strokes(t, xy[:, 1], v_min=0.005)
    stroke = average_stroke(t, xy, found, SCALED[:2])
    shape = np.column_stack([stroke.P, np.full(len(stroke.P), f_hold_n)])
    scaled = scaled_dims(smooth_derivatives(stroke.t_s, shape, 0.2)[0], (1e-3, 1e-3, 0.1))
    if scaled != SCALED:
        raise ValueError(f"the demonstration's strokes are not along y (scaled dims {scaled})")
    w = fit_forcing(stroke.t_s, shape, dmp, SCALED, window_s=0.2)
    return CompliantSkill(w, stroke.tau_s, shape[0].copy(), shape[-1].copy(), n_strokes, dmp)


def learn_force(skill: CompliantSkill, t: np.ndarray, f_z: np.ndarray, stroke: np.ndarray):
    """The skill with its force dimension from a force demonstration played on its stroke:
    f_z (T,) the filtered force the tool pressed with (N, negative down), ``stroke`` (T,) the
    stroke each sample belongs to (−1: none); the strokes' profiles over the phase averaged."""
    ks = [k for k in np.unique(stroke) if k >= 0 and np.count_nonzero(stroke == k) > 10]
    if not ks:
        raise ValueError("the force demonstration holds no complete stroke")
    n = int(round(skill.tau_s / float(np.median(np.diff(t))))) + 1
    phi = np.linspace(0.0, 1.0, n)
    profiles = []
    for k in ks:
        m = stroke == k
        tk = t[m] - t[m][0]
        profiles.append(np.interp(phi, tk / tk[-1], f_z[m]))
    mean = np.mean(profiles, axis=0)
    w = fit_forcing(phi * skill.tau_s, mean[:, None], skill.dmp, (False,), window_s=0.2)
    return skill.with_force(w[0], float(mean[0]), float(mean[-1]))


class SkillPlayer:
    """A :class:`CompliantSkill` played stroke after stroke from the forward start, f_z with the
    coupling term H (P2 (10)) when the operator corrects (``gamma`` = 1) or H is baked, and
    the H-free nominal beside it (LWPR's target is the measured minus the nominal force)."""

    def __init__(
        self, skill: CompliantSkill, strokes_n: int | None = None, lead_s: float = 0.3
    ) -> None:
        self.skill = skill
        k = skill.strokes if strokes_n is None else strokes_n
        segs = strokes(skill.weights, SCALED, skill.tau_s, (skill.start, skill.end), k)
        self.seq = StrokeSequence(skill.dmp, segs, skill.start)
        self.nominal = StrokeSequence(skill.dmp, segs, skill.start)
        model = LWPR1D.on_phase(CORRECTION_LWPR, n_fields=skill.dmp.n_basis)
        if skill.correction is not None:
            model = LWPR1D.from_state(skill.correction)
        # H applies the correction learned up to the last stroke; LWPR learns this stroke's on
        # a copy (P2's iterative learning: Δ_{k+1} = Δ_k + δy_k). Trained while it is applied,
        # each field's target would hold its neighbours' fresh corrections and H would run
        # away along the stroke.
        self.coupling = HumanCoupling(model)
        self.learning = HumanCoupling(LWPR1D.from_state(model.state()))
        if skill.h_baked:  # start on nominal + Δ̂(1): the DMP with H then plays nominal + Δ̂
            start = skill.start.copy()
            start[FZ] += self.coupling.delta(1.0)
            self.seq.reset(start)
        self.gamma = 0
        self.k = k
        # the operator corrects what they felt a reaction time ago: each correction is learned
        # at the phase of ``lead_s`` before it (an iterative-learning phase lead), or, learned
        # where it arrives, it lags the need by as much again on every pass
        self._lead = max(int(round(lead_s / 0.001)), 0)
        self._hist = np.full((self._lead + 1, 2), -1.0)  # (stroke, phase) of past ticks
        self._head = 0
        self.t = 0.0
        self.x_phase = 1.0
        self.index = 0
        self._coupling = np.zeros(3)
        self.p, self.pd, self.pdd = self.seq.dmp.p.copy(), np.zeros(3), np.zeros(3)
        self.f_nominal = float(skill.start[FZ])

    @property
    def applies_h(self) -> bool:
        return self.gamma == 1 or self.skill.h_baked

    def step(self, dt: float) -> None:
        """Advance both sequences by dt."""
        d = self.skill.dmp
        self._coupling[FZ] = self.coupling.term(
            self.seq.dmp.x, self.skill.tau_s, d.alpha_x, d.alpha_z, d.beta_z, self.gamma,
            self.skill.h_baked,
        )  # fmt: skip
        index = self.index
        p, pd, pdd, self.index, self.x_phase = self.seq.step(dt, self._coupling)
        if self.seq.index != index and self.gamma == 1:  # a stroke is done: apply its learning
            self.coupling = HumanCoupling(LWPR1D.from_state(self.learning.model.state()))
        self.p[:], self.pd[:], self.pdd[:] = p, pd, pdd
        self.f_nominal = float(self.nominal.step(dt)[0][FZ])
        self.t += dt
        self._head = (self._head + 1) % len(self._hist)
        self._hist[self._head] = self.index, self.x_phase

    @property
    def done(self) -> bool:
        return self.seq.done

    def train(self, f_corrected_z: float) -> None:
        """One LWPR sample of Δ = f_corrected − f_nominal (γ = 1), at the phase ``lead_s`` ago
        (the end of the last stroke, early in a stroke: every stroke plays the one DMP)."""
        stroke, x = self._hist[(self._head + 1) % len(self._hist)]
        if stroke >= 0:
            self.learning.train(x, f_corrected_z, self.f_nominal, self.gamma)

    def corrected(self) -> CompliantSkill:
        """The skill with the correction learned so far baked in (a new library skill)."""
        return replace(self.skill, correction=self.learning.model.state(), h_baked=True)


class SkillReference:
    """A skill as the rolling controller's reference (``ReferenceSource``): x-y and f_z from
    the :class:`SkillPlayer`, the height ``z`` held (z is force-controlled while rolling), and
    the correction δy of P2 (21) added to the force (``delta_y``, set by the station)."""

    def __init__(self, skill: CompliantSkill, z: float, strokes_n: int | None = None) -> None:
        self.player = SkillPlayer(skill, strokes_n)
        self.z = z
        self.delta_y = 0.0
        self._x, self._xd, self._xdd, self._f = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        self._dt = 0.001

    def start(self) -> np.ndarray:
        s = self.player.skill.start
        return np.array([s[0], s[1], self.z])

    def at(self, t: float) -> RollRef:
        pl = self.player
        while pl.t < t - 0.5 * self._dt:
            pl.step(self._dt)
        self._x[:] = pl.p[0], pl.p[1], self.z
        self._xd[:2], self._xdd[:2] = pl.pd[:2], pl.pdd[:2]
        self._f[2] = pl.p[FZ] + self.delta_y
        tau = pl.skill.tau_s
        phase = min(max(pl.t / tau - pl.index, 0.0), 1.0 - 1e-9)
        return RollRef(self._x, self._xd, self._xdd, self._f, pl.index, phase, pl.done)
