"""Learner parameters (P1 Table 2, §6.1), one frozen dataclass per component."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def _check_range(name: str, lo_hi: tuple[float, float], lo: float, hi: float) -> None:
    a, b = lo_hi
    if not (lo <= a <= b <= hi):
        raise ValueError(f"{name} must satisfy {lo} <= min <= max <= {hi}, got {lo_hi}")


@dataclass(frozen=True)
class AFOConfig:
    """Adaptive frequency oscillators, P1 (22)-(26), with error-driven ν and μ (P1 §6.1.2).

    Scale-free in amplitude and in time: the coupling ν acts on the error normalised by the
    signal's own amplitude, and ν and μ are given per radian of the oscillator's phase (the
    equations multiply them by ω, ω²), so one setting serves a 2 cm or a 10 cm motion, a 2 N or a
    10 N force profile, a 1 rad/s or a 4 rad/s skill. For P1's 8 cm, 2.4 rad/s demonstrations
    its ν_m ∈ [10, 100] is ν ∈ [0.3, 3.3] here, its μ_m ∈ [0.02, 0.8] is μ ∈ [0.01, 0.33].
    """

    harmonics: int = 1  # M, the Fourier terms that acquire the frequency
    locked_harmonics: int = 4  # terms fitted once locked (removes the signal's harmonics)
    lock_drive: float = 0.2  # the fundamental error below which an oscillator counts as locked
    unlock_drive: float = 0.6  # ... and above which it does not any more
    nu_range: tuple[float, float] = (0.4, 3.3)  # ν per rad: small when the error is small
    mu_range: tuple[float, float] = (0.08, 0.8)  # μ per rad
    # ν of (23) relative to ν of (22), at a locked oscillator's small error and at full error.
    # P1 uses one ν for both; as a phase-locked loop that is underdamped once ν falls to its
    # floor (ζ ≈ √(ν/2)/2 ≈ 0.2: ω swings ±4% over two periods), a quarter of it on ω damps the
    # loop (ζ ≈ 0.45). Far from the signal's frequency (full error) half of it pulls ω in: with
    # a quarter, an oscillator left at 0.8 rad/s by one skill never reached the next skill's
    # 3.5 rad/s; P1's full gain overshoots on a signal with 25% harmonics (Ω settles in 5.8
    # periods instead of 2.7).
    omega_gain: tuple[float, float] = (0.25, 0.5)
    omega0_rad_s: float = 2.0  # initial ω of every oscillator
    # lower bound (P1: Ω is a denominator in (9), (16)); P1's 1 rad/s is above the slowest
    # skills a person teaches (0.8 rad/s), which it pinned to a harmonic
    omega_min_rad_s: float = 0.5
    omega_max_rad_s: float = 20.0
    error_full: float = 0.5  # normalised error at which ν, μ reach their maximum
    # the share of the signal's amplitude its fitted fundamental leaves unexplained from which ν
    # and μ rise, and at which they reach their maximum: a signal that leaves the oscillator's
    # frequency (a new skill 3× faster) takes its fit away and, with it, the error at that
    # frequency; without this the oscillator stays there, and its third harmonic, once locked,
    # fits the new signal (a sub-harmonic lock: Ω a third of the truth)
    unexplained_range: tuple[float, float] = (0.3, 0.7)
    amplitude_floor: tuple[float, float] = (0.002, 0.2)  # motion m, force N: below, no signal
    active_ratio: float = 0.1  # a dimension carries periodic content if its fitted amplitude
    # exceeds this fraction of the largest of its group (motion or force) and the floor

    def __post_init__(self) -> None:
        if not 1 <= self.harmonics <= 4:
            raise ValueError(f"harmonics (M) must be in [1, 4], got {self.harmonics}")
        if not 0 <= self.locked_harmonics <= 8:
            raise ValueError(f"locked_harmonics must be in [0, 8], got {self.locked_harmonics}")
        if not 0.0 < self.lock_drive < self.unlock_drive <= 1.0:
            raise ValueError("need 0 < lock_drive < unlock_drive <= 1")
        _check_range("nu_range", self.nu_range, 0.0, 1000.0)
        _check_range("mu_range", self.mu_range, 0.0, 100.0)
        if not 0.1 <= self.omega_min_rad_s < self.omega_max_rad_s <= 100.0:
            raise ValueError("need 0.1 <= omega_min_rad_s < omega_max_rad_s <= 100")
        if not self.omega_min_rad_s <= self.omega0_rad_s <= self.omega_max_rad_s:
            raise ValueError(f"omega0_rad_s must lie within the bounds, got {self.omega0_rad_s}")
        _check_range("omega_gain", self.omega_gain, 0.0, 10.0)
        if self.omega_gain[0] <= 0.0:
            raise ValueError(f"omega_gain must be > 0, got {self.omega_gain}")
        if not 0.0 < self.error_full <= 10.0:
            raise ValueError(f"error_full must be in (0, 10], got {self.error_full}")
        _check_range("unexplained_range", self.unexplained_range, 0.0, 1.0)
        if self.unexplained_range[0] == self.unexplained_range[1]:
            raise ValueError("unexplained_range must have min < max")
        if not 0.0 < self.active_ratio < 1.0:
            raise ValueError(f"active_ratio must be in (0, 1), got {self.active_ratio}")


@dataclass(frozen=True)
class DMPConfig:
    """Periodic DMP, P1 (9), (11), (12)."""

    n_basis: int = 50  # N
    alpha_x: float = 20.0
    beta_x: float = 5.0
    r: float = 1.0  # amplitude modulation
    width_factor: float = 1.0 / 9.0  # h = width_factor · N²

    def __post_init__(self) -> None:
        if not 5 <= self.n_basis <= 500:
            raise ValueError(f"n_basis (N) must be in [5, 500], got {self.n_basis}")
        if not (self.alpha_x > 0 and self.beta_x > 0):
            raise ValueError("alpha_x and beta_x must be > 0")

    @property
    def h(self) -> float:
        return self.width_factor * self.n_basis**2


@dataclass(frozen=True)
class RLSConfig:
    """RLS of the DMP and force weights, P1 (13)-(17), forgetting factor from P1 (27).

    λ_fg = 1 − Ω·dt / (2π k): a memory of k periods, k short (0.5) while the error is large and
    long (8) when it is small (at 1 kHz Table 2's [0.99, 0.9996] would be 0.1–2.5 s).
    """

    p0: float = 1.0  # P(0)
    k_periods: tuple[float, float] = (0.5, 8.0)  # memory at large / small error
    error_large: float = 0.15  # relative RLS error at which memory is shortest
    error_tau_periods: float = 0.5  # low-pass of that error
    fixed_k: float | None = None  # set to freeze the memory (e.g. 8: long memory only)

    def __post_init__(self) -> None:
        _check_range("k_periods", self.k_periods, 0.05, 1000.0)
        if self.fixed_k is not None and not 0.05 <= self.fixed_k <= 1000.0:
            raise ValueError(f"fixed_k must be in [0.05, 1000], got {self.fixed_k}")
        if not self.p0 > 0.0:
            raise ValueError(f"p0 must be > 0, got {self.p0}")


@dataclass(frozen=True)
class FilterConfig:
    """State-variable filter giving x, ẋ, ẍ (and the force) for the RLS targets; its group delay
    2ζ/ω_c is compensated by learning each sample at its own, delayed phase."""

    omega_c_rad_s: float = 25.0
    zeta: float = 1.0 / math.sqrt(2.0)

    def __post_init__(self) -> None:
        if not 1.0 <= self.omega_c_rad_s <= 1000.0:
            raise ValueError(f"omega_c_rad_s must be in [1, 1000], got {self.omega_c_rad_s}")
        if not 0.3 <= self.zeta <= 2.0:
            raise ValueError(f"zeta must be in [0.3, 2], got {self.zeta}")

    @property
    def delay_s(self) -> float:
        return 2.0 * self.zeta / self.omega_c_rad_s


@dataclass(frozen=True)
class LearnerConfig:
    # Learning (oscillators, filter, RLS) runs on the mean of every `learn_every` samples; the
    # reference is produced at every sample. 4 (250 Hz at 1 kHz) keeps the accuracy of the full
    # rate (the filter and RLS average the same samples) at a third of the cost.
    learn_every: int = 4
    # Ω (P1 (10)) is committed once η passes this (its update gated by 1 − η/this instead of
    # 1 − η): while the lead passes to the robot, the SR's motion is less and less the
    # demonstration and more its own, which an Ω still following it reads with the change of
    # the robot's tracking lag (0.7% low in one run, 0.9% high in another over Zenoh; the
    # figure-eight then drifted out of phase under the operator's hand). A skill change brings
    # η to 0 within two seconds (λ1), which opens it again.
    omega_commit_eta: float = 0.1
    afo: AFOConfig = field(default_factory=AFOConfig)
    dmp: DMPConfig = field(default_factory=DMPConfig)
    rls: RLSConfig = field(default_factory=RLSConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)

    def __post_init__(self) -> None:
        if not 0.0 < self.omega_commit_eta <= 1.0:
            raise ValueError(f"omega_commit_eta must be in (0, 1], got {self.omega_commit_eta}")
        if not 1 <= self.learn_every <= 20:
            raise ValueError(f"learn_every must be in [1, 20], got {self.learn_every}")
