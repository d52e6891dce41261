"""The ladder's built-in least-squares rung (`--set estimator=least-squares`) written again as a
plain Python class through the estimator protocol, operation for operation as the compiled rung
(manip.estimators.evidence: sample_stats, window_push, window_solve), so that it gives the built-in
rung's estimates to rounding:

    manip ladder examples/least_squares.py:LeastSquares --model arm --set sensor_noise=realistic

Least squares of the measured payload torque y = u - tau_known on Psi of the measured state, over
the last R samples (the window, default the network's four samples), in units of 1 / RMS(Psi) so
that M, B and K weigh alike; the previous estimate is kept (NaN returned) until the window's
equations have full rank."""
import math

import numpy as np

from manip.estimators.evidence import PIVOT_TOL


class LeastSquares:
    def reset(self, spec):
        self.spec, self.P = spec, len(spec.params)
        self.R = spec.config.window_samples(spec.dt)     # samples in the window
        Q = self.P * self.P + self.P                      # statistics of a sample: Phi~ Phi~^T, Phi~ y
        self.window, self.total, self.s = [[0.0] * Q for _ in range(self.R)], [0.0] * Q, 0

    def update(self, q, qd, qdd, u):
        spec, P, R = self.spec, self.P, self.R
        phi = spec.payload_regressor(q, qd, qdd)          # (P, nd)
        y = u - spec.known_torque(q, qd, qdd)             # measured payload torque [N m or N]
        unit = spec.unit.tolist()
        stats = []
        for p in range(P):                                # S_pq = unit_p unit_q sum_d phi_pd phi_qd
            for r in range(P):
                a = 0.0
                for d in range(spec.ndof):
                    a += float(phi[p, d]) * float(phi[r, d])
                stats.append(a * unit[p] * unit[r])
        for p in range(P):                                # c_p = unit_p sum_d phi_pd y_d
            a = 0.0
            for d in range(spec.ndof):
                a += float(phi[p, d]) * float(y[d])
            stats.append(a * unit[p])
        slot, row = self.s % R, self.window[self.s % R]   # the sliding window, a ring of R samples
        for i, v in enumerate(stats):
            if self.s >= R:
                self.total[i] -= row[i]
            row[i] = v
            self.total[i] += v
        if slot == R - 1:                                 # summed afresh once a turn: no drift in the sum
            for i in range(len(stats)):
                a = 0.0
                for r in range(R):
                    a += self.window[r][i]
                self.total[i] = a
        self.s += 1
        pt = _cholesky_solve([[self.total[p * P + r] for r in range(P)] for p in range(P)], self.total[P * P:])
        if pt is None:
            return np.full(P, np.nan)                     # not of full rank yet: keep the previous estimate
        return np.array([unit[p] * pt[p] for p in range(P)])


def _cholesky_solve(A, b):
    """A^-1 b by the Cholesky factor of D A D, D = diag(A)^-1/2; None if A is not of full rank."""
    P = len(b)
    if not all(A[i][i] > 0.0 for i in range(P)):
        return None
    dsc = [1.0 / math.sqrt(A[i][i]) for i in range(P)]
    L = [[0.0] * P for _ in range(P)]
    for i in range(P):
        for j in range(i + 1):
            a = A[i][j] * dsc[i] * dsc[j]
            for k in range(j):
                a -= L[i][k] * L[j][k]
            if i == j:
                if not a > PIVOT_TOL:
                    return None
                L[i][i] = math.sqrt(a)
            else:
                L[i][j] = a / L[j][j]
    x = [0.0] * P
    for i in range(P):                                    # L z = D b
        a = b[i] * dsc[i]
        for k in range(i):
            a -= L[i][k] * x[k]
        x[i] = a / L[i][i]
    for i in range(P - 1, -1, -1):                        # L^T (D^-1 x) = z
        a = x[i]
        for k in range(i + 1, P):
            a -= L[k][i] * x[k]
        x[i] = a / L[i][i]
    return [x[i] * dsc[i] for i in range(P)]
