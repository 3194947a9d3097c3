"""Paced runs: the wall clock as the run's clock (``experiment.real_time``), and how late each point was.

With a real-time factor F the communication point t_k is reached no earlier than its absolute
deadline D_k = t0_wall + (t_k - t_start) / F, where t0_wall is the monotonic clock (CLOCK_MONOTONIC)
when the first step starts: every deadline is computed from t0_wall, never from the previous one,
so waiting never accumulates drift.  After step k the loop waits for D_k (the compiled loop of
step_loop.c with clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME); the Python loop here, with
sleeps of at most ``SLICE`` so that a signal is seen) and records the lateness of t_k: the wall
time past D_k at which the next step was released.  A point reached after its deadline is an
overrun; ``"overrun": "catch-up"`` (the default) then runs the late steps back to back until the
run is on time again, ``"fail"`` ends the run (exit code 4) once a point is more than
``max_lateness`` late.  A paced run's results are bit for bit those of the free run: pacing only
waits between steps.  ``report`` gives the overruns, the p50/p99/max lateness and the achieved
factor for the run summary; ``lateness_of_sample`` the optional CSV column.
"""
import time

import numpy

from ..errors import SimulationError

SLICE = 0.05      # [s] the Python loop's longest sleep: a signal is seen within it


class Pacer:
    """The deadlines and the lateness record of one paced run."""

    def __init__(self, experiment, decimation=1, pending=lambda: False):
        exp = self.experiment = experiment
        self.factor, self.policy, self.decimation, self.pending = exp.real_time, exp.overrun, decimation, pending
        self.limit = exp.max_lateness if exp.max_lateness is not None else exp.step / exp.real_time
        self.lateness = numpy.zeros(exp.n_steps + 1)       # [s] per communication point; t_0 is on time
        self.overruns, self.t0, self.done, self.ended = 0, None, 0, None

    @classmethod
    def make(cls, experiment, decimation=1, pending=lambda: False):
        """The pacer of a run, or None when it runs free (no real_time)."""
        return cls(experiment, decimation, pending) if experiment.real_time else None

    def begin(self):
        """t0_wall: the first step starts now."""
        self.t0 = time.monotonic()

    def deadline(self, k):
        """D_k [s of time.monotonic()], as step_loop.c computes it."""
        return self.t0 + (self.experiment.time(k) - self.experiment.start) / self.factor

    def reach(self, k):
        """Wait for D_k after step k, record its lateness; True when the run must fail (see ``too_late``)."""
        deadline, now = self.deadline(k), time.monotonic()
        if now >= deadline:
            self.overruns += 1
        while now < deadline and not self.pending():
            time.sleep(min(deadline - now, SLICE))
            now = time.monotonic()
        self.lateness[k] = max(0.0, now - deadline)
        self.done = k
        return self.policy == "fail" and self.lateness[k] > self.limit

    def too_late(self, k):
        """The error that ends a run whose point t_k was more than max_lateness late."""
        exp = self.experiment
        return SimulationError(
            f"real time: t = {exp.time(k):.9g} s was reached {self.lateness[k] * 1e3:.3g} ms late, more than "
            f"max_lateness = {self.limit * 1e3:.3g} ms (\"overrun\": \"fail\"): the machine cannot keep up; required "
            f"factor {self.factor:g}, achieved {self.achieved(k):.3g}; lower real_time, or allow the lateness with "
            f"max_lateness or \"overrun\": \"catch-up\"; the rows up to t = {exp.time(k):.9g} s are written")

    def achieved(self, k, now=None):
        """The real-time factor achieved up to point k: simulated time over wall time."""
        wall = (now or time.monotonic()) - self.t0
        return (self.experiment.time(k) - self.experiment.start) / wall if wall > 0 else float("inf")

    def end(self, done):
        """The run ended after ``done`` steps (called once, when it ends)."""
        if self.t0 is not None and self.ended is None:
            self.done, self.ended = done, time.monotonic()

    def lateness_of_sample(self, i):
        """The lateness of the CSV row i (the point t_{i * decimation})."""
        return float(self.lateness[i * self.decimation])

    def report(self):
        """{factor, achieved, wall, overruns, p50, p99, max} of the points reached (lateness in s); None before
        the first step."""
        if self.t0 is None:
            return None
        done, ended = self.done, self.ended or time.monotonic()
        late = self.lateness[1:done + 1]
        p50, p99, top = numpy.percentile(late, [50, 99, 100]) if done else (0.0, 0.0, 0.0)
        return {"factor": self.factor, "achieved": self.achieved(done, ended) if done else 0.0, "steps": done,
                "wall": ended - self.t0, "overruns": int(self.overruns), "p50": float(p50), "p99": float(p99),
                "max": float(top)}


def summary(report):
    """The run summary's lines about pacing (the master prints them under the run)."""
    if not report:
        return []
    ms = {k: report[k] * 1e3 for k in ("p50", "p99", "max")}
    lines = [f"real time x{report['factor']:g}: achieved x{report['achieved']:.4g} in {report['wall']:.2f} s wall, "
             f"{report['overruns']} overrun(s), lateness p50 {ms['p50']:.3f} ms, p99 {ms['p99']:.3f} ms, "
             f"max {ms['max']:.3f} ms"]
    if report["overruns"]:
        lines.append(f"the machine could not keep up at every step: {report['overruns']} of {report['steps']} "
                     f"points were late (required factor {report['factor']:g}, achieved {report['achieved']:.4g}); "
                     f"a lower real_time keeps up")
    return lines
