"""LQR with integral action as a user's controller (the protocol of :mod:`adrc_mj.agents.custom`):
``adrc-mj compare --controller examples/lqr_controller.py:make:LQR``. Designed with
python-control on the plant's linear model (ZOH at ts), a steady-state Kalman filter as
observer (current form), the integrator of e = r - y held while u saturates."""

import control
import numpy as np


class LQR:
    def __init__(self, info, q_integral=25.0, q_noise=1e-4):
        d = control.c2d(control.ss(info.linear_model), info.ts)
        A, B, C = (np.asarray(m, dtype=float) for m in (d.A, d.B, d.C))
        n, self.ts, self.u_min, self.u_max = A.shape[0], info.ts, info.u_min, info.u_max
        Aa = np.block([[A, np.zeros((n, 1))], [-info.ts * C, np.ones((1, 1))]])
        Q = np.block([[C.T @ C, np.zeros((n, 1))],
                      [np.zeros((1, n)), np.full((1, 1), q_integral)]])
        K, _, _ = control.dlqr(Aa, np.vstack([B, np.zeros((1, 1))]), Q, np.full((1, 1), 1e-2))
        _, P, _ = control.dlqe(A, B, C, [[1.0]], [[q_noise]])
        self.L = (P @ C.T / (C @ P @ C.T + q_noise)).ravel()  # current-form Kalman gain
        self.A, self.B, self.C, self.K = A, B.ravel(), C.ravel(), np.asarray(K).ravel()
        self.label, self.ref_derivatives = "LQR", 0
        self.reset()

    def reset(self, y0=0.0):
        self.x, self.xi, self.state = np.zeros(len(self.B)), 0.0, None

    def step(self, r, y, rd=()):
        x = self.x + self.L * (y - self.C @ self.x)  # estimate at this sample
        xi = self.xi + self.ts * (r - y)
        w = -self.K[:-1] @ x - self.K[-1] * xi
        u = min(max(w, self.u_min), self.u_max)
        self.xi = xi if u == w else self.xi  # no windup
        self.x = self.A @ x + self.B * u  # prediction for the next sample
        return float(u)


def make(info):
    """The factory: ``info`` is an :class:`adrc_mj.agents.custom.PlantInfo`."""
    return LQR(info)


if __name__ == "__main__":  # python examples/lqr_controller.py OUT: LQR next to eADRC
    import sys

    from adrc_mj.studies import compare

    config = compare.CompareConfig(structures=("eADRC",), seeds=1, duration=4.0,
                                   step_times=(0.1,), step_levels=(1.0,), load_times=(3.0,),
                                   loads=(0.05,),
                                   controllers=(f"{__file__}:make:LQR",))
    result = compare.run(config)
    out = sys.argv[1] if len(sys.argv) > 1 else "."
    compare.write_outputs(result, json_path=f"{out}.json", csv_path=f"{out}.csv")
    print(compare.format_table(result.metrics))
    e = result.trajectories["LQR"].e
    print(f"LQR steady error below 1 % of the step: {bool(abs(e[-200:]).max() < 0.01)}")
