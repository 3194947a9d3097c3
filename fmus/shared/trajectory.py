"""Reference trajectory q_d = offset + amplitude sin(omega t + phase) per joint, eq. (32)."""
import math


def reference(t, amplitude, omega, phase, offset):
    """q_d, dq_d/dt and d2q_d/dt2 at time t."""
    qd, dqd, ddqd = [], [], []
    for a, w, ph, off in zip(amplitude, omega, phase, offset):
        s, c = math.sin(w * t + ph), math.cos(w * t + ph)
        qd.append(off + a * s)
        dqd.append(a * w * c)
        ddqd.append(-a * w * w * s)
    return qd, dqd, ddqd
