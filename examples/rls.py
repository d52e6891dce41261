"""Recursive least squares with forgetting, through the estimator protocol (README, "Bring your
own estimator"):

    manip ladder examples/rls.py:RLS --model arm

Each completed sample gives nd equations y = Phi^T p (y = u - tau_known, the measured payload
torque; Phi the payload regressor at the measured state); RLS folds them in one sample at a time,
forgetting old samples by LAM per sample (a memory of dt / (1 - LAM) = 20 ms, so that it
forgets the object before a switch). Parameters in units of 1 / RMS(Psi), so M, B, K weigh alike."""
import numpy as np

LAM = 0.9  # forgetting factor per 2 ms sample


class RLS:
    def reset(self, spec):
        self.spec = spec
        self.p = spec.start / spec.unit                  # the estimate in units (a torque [N m or N])
        self.cov = np.eye(len(spec.params)) * 1e4        # its covariance: a vague start

    def update(self, q, qd, qdd, u):
        phi = self.spec.payload_regressor(q, qd, qdd) * self.spec.unit[:, None]   # (P, nd)
        err = u - self.spec.known_torque(q, qd, qdd) - phi.T @ self.p             # prediction error (nd,)
        gain = self.cov @ phi @ np.linalg.inv(LAM * np.eye(len(err)) + phi.T @ self.cov @ phi)
        self.p = self.p + gain @ err
        self.cov = (self.cov - gain @ phi.T @ self.cov) / LAM
        return self.p * self.spec.unit
