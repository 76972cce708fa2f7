"""Time-domain passivity of the teleoperation channel (TDPA): observers and controllers for the
position–force architecture of P1 (8) and (2) (P1 §6.2; Ryu, Artigas & Preusche 2010,
"A passive bilateral control scheme for a teleoperator with time-varying communication delay").

The channel is a two-port that carries, forward, the teacher's velocity (the student's
teleoperation reference ẋ_d of P1 (8)) and the operator's force f_d = f_h (its feed-forward in
(8)), and, back, the student's contact force (rendered on the teacher, P1 (2)). Power is measured
on the signals the channel carries, effort × flow, at each end (> 0: into the channel):

- teacher port:  f_ext,rx · ẋ_t  (the rendered force is −f_ext,rx: the operator pushing the handle
  against what it feels puts energy in; the rendering pushing the hand takes it out)
  and  f_h · ẋ_t  (the operator's work on the handle, which the force channel forwards; only
  its input is counted: it cannot be taken out at the teacher)
- student port:  −(1 − η) f_ext · ẋ_d  and  −(1 − η) f_d,rx · ẋ_s  (weighted by how much (8)
  drives the robot; < 0: the channel drives the student's position loop or pushes the robot;
  only the first one's input is counted: it is what the rendering may give back)

With no delay the two ends balance. A delayed or lossy channel can put out more than it took
in. Each end keeps its cumulative energy in and out (``e_in``, ``e_out``, sent in every message:
cumulative values survive loss and reordering) and observes

    E_obs = E_in,peer(t − T) − E_out(t) ≥ 0           (the energy flowing towards this end)

When a tick's output would make E_obs negative, the end's passivity controller dissipates the
excess. At the teacher an impedance-type controller damps the rendering, f' = f − α ẋ_t. At the
student an impedance-type controller damps the robot, −α ẋ_s (the forwarded force less α ẋ_s),
and, for what that cannot take (a robot at rest), an admittance-type one bends the velocity
reference, ẋ_d' = ẋ_d − β f_ext, whose integral is a position drift added to x_d (returned when
the channel has energy to spare). Pure: state and ``dt`` in, state out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TdpaConfig:
    enabled: bool = False  # observers always run; the controllers act only when enabled
    # A delayed stiffness k felt through the channel acts on the handle as a negative damping
    # k·τ (τ: round trip). The teacher gives it back with a local damper of k·τ along the
    # table's normal while in contact (at most max_delay_damping): the contact mode stays
    # damped as on a fast link, and the handle stays free across the table. k: the stiffness of
    # a rigid contact felt through the student's 2 kN/m coupling in series with an equally
    # stiff environment. 0 disables it. Passive (it only dissipates); part of TDPA on.
    delay_damping_n_m: float = 1000.0
    max_delay_damping_ns_m: float = 200.0
    drift_return_s: float = 0.5  # time constant at which the student's drift is returned
    max_drift_m: float = 1.0  # the drift is clipped here (the controller then saturates)

    def __post_init__(self) -> None:
        for name in ("delay_damping_n_m", "max_delay_damping_ns_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"tdpa.{name} must be a number >= 0, got {value!r}")
        for name in ("drift_return_s", "max_drift_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"tdpa.{name} must be a positive number, got {value!r}")


class PassivityPort:
    """One end of the two-port: its observer, and its record of dissipation.

    ``e_in`` / ``e_out`` are cumulative (J, never negative). Energies of the peer are taken
    relative to the first message after the peer (re)appeared (:meth:`restart`), so a restarted
    peer, whose counters start from 0 again, does not look like a huge deficit.
    """

    def __init__(self) -> None:
        self.e_in = 0.0
        self.e_out = 0.0
        self.dissipated_j = 0.0
        self.active_ticks = 0  # ticks on which the controller acted
        self.min_observed_j = 0.0
        self.observed_j = 0.0
        self._peer_base = 0.0
        self._out_base = 0.0

    def restart(self, peer_e_in: float) -> None:
        """The peer (re)appeared with cumulative input ``peer_e_in``: observe from here."""
        self._peer_base = peer_e_in
        self._out_base = self.e_out

    def available(self, peer_e_in: float) -> float:
        """E_obs before this tick's output: energy the peer put in and this end has not put out."""
        return (peer_e_in - self._peer_base) - (self.e_out - self._out_base)

    def record(self, power_in: float, dt: float, peer_e_in: float) -> None:
        """Account one tick's power into the channel at this end (negative: out of it)."""
        if power_in >= 0.0:
            self.e_in += power_in * dt
        else:
            self.e_out -= power_in * dt
        self.observed_j = self.available(peer_e_in)
        if self.observed_j < self.min_observed_j:
            self.min_observed_j = self.observed_j

    def state(self) -> dict:
        return {
            "e_in_j": self.e_in,
            "e_out_j": self.e_out,
            "dissipated_j": self.dissipated_j,
            "active_ticks": self.active_ticks,
            "min_observed_j": self.min_observed_j,
            "observed_j": self.observed_j,
        }


class TeacherPassivity:
    """The teacher's end: the observer of the rendering (the velocity–force pair), the input
    of the forwarded-force channel, and the impedance-type controller on the rendering."""

    def __init__(self, cfg: TdpaConfig) -> None:
        self.cfg = cfg
        self.port = PassivityPort()
        self.e_in_force = 0.0  # cumulative operator work on the handle, forwarded as f_d, J
        self.alpha = 0.0  # the controller's damping this tick, N s/m

    def step(
        self,
        f_render: np.ndarray,
        f_h: np.ndarray,
        xd: np.ndarray,
        peer_e_in: float,
        dt: float,
    ) -> np.ndarray:
        """The rendered force after the controller. ``f_render``: the force the channel puts on
        the handle (−f_ext,rx, scaled); ``f_h``: the operator's force (forwarded); ``xd``: the
        handle's velocity; ``peer_e_in``: the student's cumulative input, as received."""
        port = self.port
        self.alpha = 0.0
        f, fh, v = f_render.tolist(), f_h.tolist(), xd.tolist()  # three numbers: plain floats
        p_fh = _dot(fh, v)
        if p_fh > 0.0:
            self.e_in_force += p_fh * dt
        p_in = -_dot(f, v)  # the rendering's power into the channel
        if p_in < 0.0 and self.cfg.enabled:
            w = -p_in * dt  # energy this tick's rendering would put out
            excess = w - max(port.available(peer_e_in), 0.0)
            v2 = _dot(v, v)
            if excess > 0.0 and v2 > 0.0:
                # f' = f − α ẋ: dissipates α|ẋ|²dt, never more than the tick's own output
                alpha = min(excess, w) / (dt * v2)
                f_render = np.array([f[i] - alpha * v[i] for i in range(3)])
                port.dissipated_j += alpha * v2 * dt
                port.active_ticks += 1
                p_in += alpha * v2
                self.alpha = alpha
        port.record(p_in, dt, peer_e_in)
        return f_render

    def delay_damping(self, round_trip_s: float | None) -> float:
        """The handle's delay damping, N s/m, for a measured round trip (0 when off)."""
        if not self.cfg.enabled or round_trip_s is None or round_trip_s <= 0.0:
            return 0.0
        return min(self.cfg.delay_damping_n_m * round_trip_s, self.cfg.max_delay_damping_ns_m)

    def state(self) -> dict:
        return {**self.port.state(), "e_in_force_j": self.e_in_force}


class StudentPassivity:
    """The student's end: observers of the velocity–force pair (``port``) and of the forwarded
    force (``force_port``); the admittance-type controller on ẋ_d, with the position drift it
    leaves (added to x_d), and the impedance-type one on the robot."""

    def __init__(self, cfg: TdpaConfig) -> None:
        self.cfg = cfg
        self.port = PassivityPort()
        self.force_port = PassivityPort()
        self.drift = np.zeros(3)  # ∫(ẋ_d' − ẋ_d) dt, m
        self.alpha = 0.0
        self.beta = 0.0

    def restart(self, peer_e_in: float, peer_e_in_force: float) -> None:
        self.port.restart(peer_e_in)
        self.force_port.restart(peer_e_in_force)

    def reset_drift(self) -> None:
        self.drift = np.zeros(3)

    def step(
        self,
        xd_d: np.ndarray,
        f_d: np.ndarray,
        f_ext: np.ndarray,
        xd: np.ndarray,
        weight: float,
        peer_e_in: float,
        peer_e_in_force: float,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_d offset, ẋ_d', damping force to add to the command) after the controllers.
        ``xd_d``, ``f_d``: the teacher's velocity and the operator's force as received;
        ``xd``: the robot's velocity; ``weight``: 1 − η, how much (8) drives the robot;
        ``peer_e_in``, ``peer_e_in_force``: the teacher's cumulative inputs, as received."""
        cfg, port, fport = self.cfg, self.port, self.force_port
        # three numbers each: plain floats (numpy costs more per call than this arithmetic)
        f = [weight * c for c in f_ext.tolist()]
        v_d0, v = xd_d.tolist(), xd.tolist()
        self.alpha = self.beta = 0.0
        damping = [0.0, 0.0, 0.0]
        drift = self.drift.tolist()
        # the part of ẋ_d paid from the force channel: the drift's return
        v_d, v_ret_paid = self._return_drift(v_d0, f, drift, peer_e_in_force, dt)
        v2 = _dot(v, v)
        # the velocity–force pair: out when the reference drives the robot into its contact
        p_ref = _dot(f, [a - b for a, b in zip(v_d, v_ret_paid, strict=True)])
        if p_ref > 0.0 and cfg.enabled:
            excess = p_ref * dt - max(port.available(peer_e_in), 0.0)
            f2 = _dot(f, f)
            if excess > 0.0 and f2 > 0.0:  # bend the reference: ẋ_d' = ẋ_d − β f_ext
                self.beta = min(excess / (dt * f2), p_ref / f2)
                v_d = [a - self.beta * b for a, b in zip(v_d, f, strict=True)]
                port.dissipated_j += self.beta * f2 * dt
                port.active_ticks += 1
                p_ref -= self.beta * f2
        port.record(-p_ref, dt, peer_e_in)
        # the forwarded force: out when it pushes the robot along its motion
        p_force = weight * _dot(f_d.tolist(), v)
        if p_force > 0.0 and cfg.enabled:
            excess = p_force * dt - max(fport.available(peer_e_in_force), 0.0)
            if excess > 0.0 and v2 > 0.0:  # damp the robot: f_d' = f_d − α ẋ_s
                self.alpha = min(excess / (dt * v2), p_force / v2)
                damping = [-self.alpha * c for c in v]
                fport.dissipated_j += self.alpha * v2 * dt
                fport.active_ticks += 1
                p_force -= self.alpha * v2
        # its input is not counted: the robot pushing back returns nothing the teacher could use
        fport.record(-max(p_force, 0.0), dt, peer_e_in_force)
        if cfg.enabled:
            lim = cfg.max_drift_m
            self.drift = np.array(
                [min(max(drift[i] + (v_d[i] - v_d0[i]) * dt, -lim), lim) for i in range(3)]
            )
        return self.drift, np.array(v_d), np.array(damping)

    def _return_drift(
        self, v_d0: list, f: list, drift: list, peer_e_in_force: float, dt: float
    ) -> tuple[list, list]:
        """(ẋ_d with the drift's return added, the part of it paid from the force channel):
        the drift returns at 1/drift_return_s; where that drives the robot into its contact it
        is paid with the operator's forwarded energy (the force channel's surplus), and where
        that is short it waits."""
        cfg, fport = self.cfg, self.force_port
        v_d, paid = list(v_d0), [0.0, 0.0, 0.0]
        if cfg.enabled and any(drift):
            v_ret = [-c / cfg.drift_return_s for c in drift]
            cost = _dot(f, v_ret) * dt
            if cost <= 0.0:
                v_d = [a + b for a, b in zip(v_d, v_ret, strict=True)]
            elif cost <= fport.available(peer_e_in_force):
                v_d = [a + b for a, b in zip(v_d, v_ret, strict=True)]
                fport.e_out += cost
                paid = v_ret
        return v_d, paid

    def state(self) -> dict:
        return {
            **self.port.state(),
            "force_channel": self.force_port.state(),
            "min_observed_j": min(self.port.min_observed_j, self.force_port.min_observed_j),
            "dissipated_j": self.port.dissipated_j + self.force_port.dissipated_j,
        }


def _dot(a: list[float], b: list[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
