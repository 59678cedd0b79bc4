"""The grid supervisor of Hespanha, Liberzon and Morse (1999) written for
SciPy's `solve_ivp` with event functions, independently of hybridsim's
code (book/src/model.md sections 1-6), to compare switch times and speed.

State: the plant (x1, x2, θ), one estimator (x_p, y_p, z_p) per candidate in
Brockett coordinates, and the scaled performance signals
π̄_p = e^{λ(t − t0)} π_p (π̄_p' = e^{λ(t − t0)} |e_p|²; π itself decays below
any absolute tolerance within λt ≈ 30, π̄ does not). The hysteresis test
π_σ ≥ (1 + h) min π is the same on π̄. The switching logic is integrated
piecewise: a terminal event ends each piece, and the loop applies the jump.

    python python/benchmarks/scipy_parking.py      # times both against hybridsim
"""

from __future__ import annotations

import json
import math
import pathlib
import time
from typing import Dict, List, Tuple

import numpy as np
from scipy.integrate import solve_ivp

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "models" / "parking-exact.json"


class Supervisor:
    """The exact-regulation supervisor over a finite grid of candidates."""

    def __init__(self, doc: Dict) -> None:
        assert doc["regulation"] == "exact" and doc["estimator_init"] == "zero"
        g1, g2 = doc["candidates"]["grid"]
        self.P = np.array([(a, b) for a in g1 for b in g2])  # p1 major, as hybridsim orders them
        self.n = len(self.P)
        self.p_true = np.array(doc["p_true"])
        self.lam, self.h, self.delta, self.pi0 = doc["lambda"], doc["h"], doc["delta"], doc["pi0"]
        self.x0 = np.array(doc["x0"], dtype=float)
        self.t_end = doc["t_end"]

    def y0(self) -> np.ndarray:
        # Estimators at 0, π̄_p(0) = π0.
        return np.concatenate([self.x0, np.zeros(3 * self.n), np.full(self.n, self.pi0)])

    def control(self, k: int, s: int, y: np.ndarray) -> Tuple[float, float, float, float, float]:
        """(w1, w2, x, yb, z, q) of candidate k's control at state y."""
        x1, x2, th = y[0], y[1], y[2]
        sn, cs = math.sin(th), math.cos(th)
        q = x1 * sn - x2 * cs
        x = x1 * cs + x2 * sn
        z = 2 * q - th * x
        p1, p2 = self.P[k]
        xp, yp, zp = y[3 + 3 * k : 6 + 3 * k]
        r = math.hypot(xp, yp)
        if s == 1 and r != 0.0:
            ex, ey = xp - x, yp - th
            cos, sin = xp / r, yp / r
            omega = ey - yp * r - zp * cos
            w1 = (q * omega + ex - xp * r + zp * sin) / p1
            w2 = omega / p2
        else:
            w1, w2 = (1 + q) / p1, 1 / p2
        return w1, w2, x, th, z, q

    def rhs(self, t: float, y: np.ndarray, k: int, s: int) -> np.ndarray:
        w1, w2, x, yb, z, q = self.control(k, s, y)
        th = y[2]
        dy = np.empty_like(y)
        dy[0] = self.p_true[0] * w1 * math.cos(th)
        dy[1] = self.p_true[0] * w1 * math.sin(th)
        dy[2] = self.p_true[1] * w2
        P = self.P
        f = P[:, 0] * w1 - P[:, 1] * w2 * q
        g = P[:, 1] * w2
        e = y[3 : 3 + 3 * self.n].reshape(self.n, 3)
        de = dy[3 : 3 + 3 * self.n].reshape(self.n, 3)
        de[:, 0] = -(e[:, 0] - x) + f
        de[:, 1] = -(e[:, 1] - yb) + g
        de[:, 2] = -(e[:, 2] - z) + x * g - yb * f
        err2 = (e[:, 0] - x) ** 2 + (e[:, 1] - yb) ** 2 + (e[:, 2] - z) ** 2
        dy[3 + 3 * self.n :] = math.exp(self.lam * t) * err2
        return dy

    def pibar(self, y: np.ndarray) -> np.ndarray:
        return y[3 + 3 * self.n :]

    def simulate(self, method: str = "DOP853", rtol: float = 1e-10, atol: float = 1e-12):
        """Switch list [(t, σ)] and the final state; counts RHS evaluations."""
        t, y = 0.0, self.y0()
        k = int(np.argmin(self.pibar(y)))  # ties: the lowest index
        switches: List[Tuple[float, Tuple[float, float]]] = [(0.0, tuple(self.P[k]))]
        nfev = 0

        def start_dwell(t, y, k):
            xp, yp = y[3 + 3 * k], y[4 + 3 * k]
            return (1, None) if math.hypot(xp, yp) != 0.0 else (0, t + self.delta)

        s, deadline = start_dwell(t, y, k)
        while t < self.t_end:
            if s == 0:
                # Dwell: escape control until the deadline, no switching test.
                sol = solve_ivp(self.rhs, (t, min(deadline, self.t_end)), y, method=method,
                                rtol=rtol, atol=atol, args=(k, 0))
                nfev += sol.nfev
                t, y = sol.t[-1], sol.y[:, -1]
                s = 1  # dwell_end; the test applies from this instant on
                if self.hysteresis(y, k) >= 0:
                    k = self.switch(t, y, switches)
                    s, deadline = start_dwell(t, y, k)
                continue

            def guard(t, y, k, s):
                return self.hysteresis(y, k)

            guard.terminal, guard.direction = True, 1
            sol = solve_ivp(self.rhs, (t, self.t_end), y, method=method, rtol=rtol, atol=atol,
                            args=(k, 1), events=guard)
            nfev += sol.nfev
            if sol.status == 1:
                t, y = sol.t_events[0][0], sol.y_events[0][0]
                k = self.switch(t, y, switches)
                s, deadline = start_dwell(t, y, k)
            else:
                t, y = sol.t[-1], sol.y[:, -1]
        return switches, y, nfev

    def hysteresis(self, y: np.ndarray, k: int) -> float:
        """π̄_σ − (1 + h) min π̄, relative to min π̄ (≥ 0: switch)."""
        pb = self.pibar(y)
        m = pb.min()
        return (pb[k] - (1 + self.h) * m) / m

    def switch(self, t, y, switches) -> int:
        k = int(np.argmin(self.pibar(y)))
        switches.append((t, tuple(self.P[k])))
        return k


def main() -> None:
    import hybridsim

    doc = json.loads(SCENARIO.read_text())
    sup = Supervisor(doc)
    rtol, atol = doc["solver"]["rtol"], doc["solver"]["atol"]
    r = hybridsim.run(SCENARIO)
    ours = [(e["t"], tuple(e["to"]["sigma"])) for e in r.events if e["kind"] in ("initial", "switch")]
    rows = []
    for method in ["RK45", "DOP853"]:
        t0 = time.perf_counter()
        sw, y, nfev = sup.simulate(method, rtol, atol)
        dt = time.perf_counter() - t0
        worst = max(abs(a[0] - b[0]) for a, b in zip(sw, ours))
        rows.append((method, dt, nfev, len(sw) - 1, worst))
    reps = 50
    for method in ["dopri5", "dop853"]:
        engine = []
        t0 = time.perf_counter()
        for _ in range(reps):
            r = hybridsim.run(SCENARIO, solver__method=method)
            engine.append(r.stats["wall_s"])
        wall = (time.perf_counter() - t0) / reps
        if method == "dopri5":
            py = wall
        engine_s = sorted(engine)[reps // 2]
        print(f"hybridsim.run ({method}): {wall * 1e3:.2f} ms per run from Python; the engine's own time "
              f"{engine_s * 1e3:.2f} ms (median): {wall / engine_s:.2f}x; {r.stats['rhs_evals']} RHS evaluations, "
              f"{r.summary['switches']} switches")
    for method, dt, nfev, n, worst in rows:
        print(f"solve_ivp {method}: {dt * 1e3:.1f} ms, {nfev} RHS evaluations, {n} switches, "
              f"switch times within {worst:.1e} of hybridsim's: {dt / py:.0f}x hybridsim.run")


if __name__ == "__main__":
    main()
