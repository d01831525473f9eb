"""The robot simulator's manoeuvres (docs/simulate-robot.md): VFR sweeps, FSP steps and slow
spirals as continuous-time programmes sampled later at the command rate, and their truth (the
increasing-rate intervals of the noise-free rate, or the constant-rate holds)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

LEAD_IN_S = 1.5   # straight driving before a manoeuvre (also lets the gyro bias be seen)
TAIL_S = 1.0


# ---------------------------------------------------------------------------------------------
# manoeuvre commands (continuous-time programmes, sampled later at the command rate)


@dataclass
class Programme:
    """Piecewise programme: each block has a speed and a rate function of time."""
    blocks: list[dict[str, Any]]
    end_s: float


def _vfr_block(t0: float, speed: float, amp: float, period0: float, dperiod: float,
               period_min: float) -> dict[str, Any]:
    periods = []
    p = period0
    while p >= period_min - 1e-12:
        periods.append(p)
        p = period0 - len(periods) * dperiod  # T = T0 - k dt (Eq 4)
        if dperiod <= 0:
            break
    starts = t0 + LEAD_IN_S + np.concatenate(([0.0], np.cumsum(periods)[:-1]))
    return {"kind": "vfr", "start": t0, "turn_start": t0 + LEAD_IN_S,
            "turn_end": float(starts[-1] + periods[-1]), "end": float(starts[-1] + periods[-1] + TAIL_S),
            "speed": speed, "amp": amp, "cycle_starts": starts, "periods": np.array(periods)}


def _steps_block(t0: float, speed: float, rates: list[float], hold: float, kind: str) -> dict[str, Any]:
    starts = t0 + LEAD_IN_S + hold * np.arange(len(rates))
    return {"kind": kind, "start": t0, "turn_start": t0 + LEAD_IN_S,
            "turn_end": float(starts[-1] + hold), "end": float(starts[-1] + hold + TAIL_S),
            "speed": speed, "rates": np.array(rates), "hold": hold, "hold_starts": starts}


def programme(manoeuvre: str, speeds: list[float], amp: float, duration: float | None,
               vfr: dict[str, float], hold_s: float | None, steps: int | None) -> Programme:
    def one(t0: float, v: float) -> list[dict[str, Any]]:
        if manoeuvre == "vfr":
            return [_vfr_block(t0, v, amp, vfr["t0"], vfr["dt"], vfr["t_min"])]
        if manoeuvre == "fsp":
            n = steps or 15
            hold = hold_s or 0.5
            rates = [amp * (i + 1) / n for i in range(n)]
            b1 = _steps_block(t0, v, rates, hold, "fsp")
            b2 = _steps_block(b1["end"], v, [-r for r in rates], hold, "fsp")
            return [b1, b2]
        n = steps or 15
        hold = hold_s or 5.0
        return [_steps_block(t0, v, [amp * (i + 1) / n for i in range(n)], hold, "spiral")]

    blocks: list[dict[str, Any]] = []
    t = 0.0
    per_speed = None if duration is None else duration / len(speeds)
    for v in speeds:
        t_group = t
        while True:
            new = one(t, v)
            if per_speed is not None and blocks and new[-1]["end"] > t_group + per_speed + 1e-9 \
                    and t > t_group:
                break
            blocks.extend(new)
            t = new[-1]["end"]
            if per_speed is None or t >= t_group + per_speed - 1e-9:
                break
    end = t if duration is None else min(t, duration) if duration >= t else duration
    return Programme(blocks, float(end if duration is None else duration))


def command(prog: Programme, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous rate command, speed command and command frequency (Hz, 0 for holds) at tq."""
    rate = np.zeros_like(tq)
    speed = np.zeros_like(tq)
    freq = np.zeros_like(tq)
    for b in prog.blocks:
        inb = (tq >= b["start"]) & (tq < b["end"])
        speed[inb] = b["speed"]
        turn = (tq >= b["turn_start"]) & (tq < b["turn_end"])
        if not turn.any():
            continue
        tt = tq[turn]
        if b["kind"] == "vfr":
            k = np.searchsorted(b["cycle_starts"], tt, side="right") - 1
            ph = 2 * np.pi * (tt - b["cycle_starts"][k]) / b["periods"][k]
            rate[turn] = b["amp"] * np.sin(ph)
            freq[turn] = 1.0 / b["periods"][k]
        else:
            k = np.clip(((tt - b["turn_start"]) / b["hold"]).astype(int), 0, len(b["rates"]) - 1)
            rate[turn] = b["rates"][k]
    if prog.blocks:
        tail = tq >= prog.blocks[-1]["end"]
        speed[tail] = prog.blocks[-1]["speed"]
    return rate, speed, freq


# ---------------------------------------------------------------------------------------------
# truth: true increasing-rate intervals


def true_rises(t: np.ndarray, w: np.ndarray, prog: Programme,
               amp_cmd: float) -> list[dict[str, Any]]:
    """Zero crossing -> peak of each lobe of the noise-free rate during the VFR sweeps."""
    out: list[dict[str, Any]] = []
    dt = t[1] - t[0]
    for b in prog.blocks:
        if b["kind"] != "vfr":
            continue
        i0 = int(np.searchsorted(t, b["turn_start"]))
        i1 = min(int(np.searchsorted(t, b["end"])), t.size)
        ww = w[i0 - 1:i1] if i0 > 0 else w[i0:i1]
        tt = t[i0 - 1:i1] if i0 > 0 else t[i0:i1]
        s = np.sign(ww)
        # crossings: sign changes between consecutive samples (the start from rest counts too)
        nz = np.flatnonzero(s != 0)
        if nz.size < 2:
            continue
        flips = nz[np.flatnonzero(np.diff(s[nz]) != 0) + 1]  # first sample of each new lobe
        first = nz[0]
        lobe_starts = np.concatenate(([first], flips))
        lobe_ends = np.concatenate((flips, [ww.size]))
        half_starts = []
        for ls in lobe_starts:
            a = ls - 1
            if a >= 0 and ww[a] != 0 and ww[ls] != ww[a]:
                tz = tt[a] + (0 - ww[a]) / (ww[ls] - ww[a]) * dt
            else:
                # from rest: the rate leaves zero at the command step, the first non-zero sample
                tz = tt[ls]
            half_starts.append(tz)
        cz = b["turn_start"] + np.concatenate(
            [[cs, cs + p / 2] for cs, p in zip(b["cycle_starts"] - b["turn_start"], b["periods"])])
        cf = np.repeat(1.0 / b["periods"], 2)
        for li, (ls, le) in enumerate(zip(lobe_starts, lobe_ends)):
            seg = np.abs(ww[ls:le])
            p = ls + int(np.argmax(seg))
            if 0 < p < ww.size - 1:
                y0, y1, y2 = abs(ww[p - 1]), abs(ww[p]), abs(ww[p + 1])
                den = y0 - 2 * y1 + y2
                off = 0.5 * (y0 - y2) / den if den < 0 else 0.0
                peak_abs = y1 - 0.25 * (y0 - y2) * off
            else:
                off, peak_abs = 0.0, abs(ww[p])
            if p >= ww.size - 2:
                continue  # the block ended mid-lobe
            tz = half_starts[li]
            sign = int(np.sign(ww[ls]))
            k = int(np.searchsorted(cz, tz + 1e-9, side="right")) - 1
            # lag > quarter period: the half cycle whose sign matches
            if k >= 0 and (k % 2 == 0) != (sign > 0):
                k -= 1
            f = float(cf[k]) if 0 <= k < cf.size else float("nan")
            out.append({"start_s": float(tz), "end_s": float(tt[p] + off * dt),
                        "direction": "left" if sign > 0 else "right",
                        "peak_rate": float(sign * peak_abs), "frequency_hz": f,
                        "speed": float(b["speed"]), "followed": bool(peak_abs >= 0.5 * amp_cmd),
                        "from_yaw_rest": li == 0})
    return out


def true_holds(prog: Programme, t: np.ndarray, w: np.ndarray, settle: float) -> list[dict[str, Any]]:
    out = []
    for b in prog.blocks:
        if b["kind"] not in ("fsp", "spiral"):
            continue
        for s0, r in zip(b["hold_starts"], b["rates"]):
            lo, hi = s0 + settle, s0 + b["hold"]
            m = (t >= lo) & (t < hi)
            out.append({"start_s": float(lo), "end_s": float(hi), "command_rate": float(r),
                        "mean_rate": float(w[m].mean()) if m.any() else float("nan"),
                        "direction": "left" if r > 0 else "right", "speed": float(b["speed"])})
    return out
