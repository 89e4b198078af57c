"""What the agent learns of its own drive while it drives: the speed scale and the lag.

No car is the nominal one: its wheels roll a little further or shorter than the nominal
radius says (tyres, wear), and its motor controller's speed loop follows a set-point with a
lag that depends on the motor, the gearing and the controller's gains. The agent measures
both, online, from what it has anyway:

- the scale κ = distance along the path seen by the mocap ÷ distance the wheels report
  (ERPM × nominal radius), over windows of ≥ `window_m`, blended with weight `blend`;
- the time constant τ of the speed loop, a least-squares fit of dv/dt = (v_cmd − v) / τ over
  the motor controller's status (wheel speed) while it follows a set-point, with exponential
  forgetting. The slope dv/dt is the noisy side (a status is stamped on arrival), so it is
  the one regressed on: fitted the other way round its noise would shrink τ (by a third,
  measured in a run). The set-point of a sample is the one in force over its interval, time
  averaged: the agent sends one every step, and fitted against the latest one τ came out up
  to 16 times too long (a lag the wheels had not yet had time to answer), which made the
  tracker's lead overshoot and the set-points swing wider still. Samples near the current
  limit, or with the set-point next to the speed, say nothing of τ and are skipped.

Until a figure has been measured, the nominal one holds (κ = 1; τ None: the tracker's nominal
lag). Pure.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class DriveModelParams:
    tau_range: tuple[float, float] = (0.02, 1.0)  # [s] what the fit may say
    scale_range: tuple[float, float] = (0.75, 1.25)
    window_m: float = 0.5  # [m] of wheel travel per scale measurement
    blend: float = 0.5  # weight of a new scale measurement
    forget: float = 0.995  # per status sample of the τ fit (≈ 4 s at 50 Hz)
    min_lag: float = 0.005  # [m/s] set-point this near the speed: no sample of τ
    max_accel: float = 1.2  # [m/s²] above this the current limit, not τ, sets the slope
    min_weight: float = 0.01  # [(m/s)²] of evidence (Σ lag²) before the fit says τ


@dataclass(slots=True)
class DriveModel:
    params: DriveModelParams = DriveModelParams()
    scale: float = 1.0  # true distance per nominal wheel distance
    _wheel_m: float = 0.0  # this window's wheel travel [m], nominal
    _seen_m: float = 0.0  # and the mocap's along the path [m]
    _sll: float = 0.0  # τ fit: Σ lag², Σ accel · lag (lag = v_cmd − v)
    _sal: float = 0.0
    _last: tuple[int, float] | None = None  # (t_ns, v) of the last status
    _cmd: float | None = None  # [m/s, nominal] the set-point in force (None: braking)
    _cmd_ns: int = 0  # since when it counts towards this interval
    _cmd_area: float = 0.0  # [m] ∫ set-point dt since the last status
    _cmd_gap: bool = True  # part of this interval was not under a set-point

    @property
    def tau(self) -> float | None:
        """[s] the speed loop's lag as measured; None until there is evidence enough."""
        p = self.params
        if self._sll < p.min_weight or self._sal <= 0.0:
            return None
        lo, hi = p.tau_range
        return max(lo, min(hi, self._sll / self._sal))

    def on_command(self, t_ns: int, v_cmd: float | None) -> None:
        """The agent told the controller `v_cmd` [m/s, nominal] at `t_ns` (None: brake or
        release: not the speed loop)."""
        self._close(t_ns)
        self._cmd = v_cmd

    def _close(self, t_ns: int) -> None:
        """Count the set-point in force up to `t_ns` into this interval."""
        dt = t_ns - self._cmd_ns
        if dt > 0:
            if self._cmd is None:
                self._cmd_gap = True
            else:
                self._cmd_area += self._cmd * dt / 1e9
            self._cmd_ns = t_ns

    def on_status(self, t_ns: int, v: float) -> None:
        """A wheel speed `v` [m/s, nominal] at `t_ns`: one sample of the speed loop, against
        the set-point in force since the last status."""
        p, last = self.params, self._last
        self._close(t_ns)
        area, gap = self._cmd_area, self._cmd_gap
        self._cmd_area, self._cmd_gap, self._cmd_ns = 0.0, False, max(self._cmd_ns, t_ns)
        self._last = (t_ns, v)
        if last is None or gap or t_ns <= last[0]:
            return
        t0, v0 = last
        dt = (t_ns - t0) / 1e9
        accel = (v - v0) / dt
        lag = area / dt - 0.5 * (v + v0)  # at the interval's middle
        if abs(lag) < p.min_lag or abs(accel) > p.max_accel:
            return
        self._sll = p.forget * self._sll + lag * lag
        self._sal = p.forget * self._sal + accel * lag

    def on_travel(self, wheel_m: float, seen_m: float) -> None:
        """Travel since the last call: by the wheels (nominal) and along the path (mocap)."""
        p = self.params
        self._wheel_m += wheel_m
        self._seen_m += seen_m
        if self._wheel_m < p.window_m:
            return
        lo, hi = p.scale_range
        measured = max(lo, min(hi, self._seen_m / self._wheel_m))
        self.scale += p.blend * (measured - self.scale)
        self._wheel_m = self._seen_m = 0.0
