"""Test FMU: a clock whose do_step misbehaves from t >= at on, as Python code inside an FMU can.

mode 0: none; 1: segfault (ctypes reads address 0); 2: os.abort(); 3: os._exit(0);
4: busy loop; 5: sleep; 6: log "100% done %s" (pythonfmu passes the text as a printf format);
7: log a warning; 8: change the working directory to /; 9: fork a helper that sleeps (its pid
written to $COSIMERR_PIDFILE), then segfault; 10: write a zero-length frame to every pipe it can
(the isolation protocol's stray frame), then step on; 11: fill the shared block of values of its
process (cosim.fmi.isolation.shared, "memfd:cosim-values" in /proc/self/maps) with 0xff, then sleep 0.3 s.
"""
import ctypes
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class CosimErrCrashPy(Fmi2Slave):
    description = "do_step crashes, hangs or logs a format string from t = at on (test FMU for isolation)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.mode = 0
        self.at = 0.5
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.time))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def do_step(self, current_time, step_size):
        if current_time >= self.at - 1e-9:
            if self.mode == 1:
                ctypes.string_at(0)
            elif self.mode == 2:
                os.abort()
            elif self.mode == 3:
                os._exit(0)
            elif self.mode == 4:
                while True:
                    pass
            elif self.mode == 5:
                time.sleep(1000)
            elif self.mode == 6:
                self.log("100% done %s", Fmi2Status.ok)
            elif self.mode == 7:
                self.log(f"cosimerr: careful at t = {current_time:g}", Fmi2Status.warning)
            elif self.mode == 8:
                os.chdir("/")
            elif self.mode == 9:
                helper = os.fork()
                if helper == 0:
                    time.sleep(1000)
                    os._exit(0)
                with open(os.environ["COSIMERR_PIDFILE"], "w") as fh:
                    fh.write(str(helper))
                ctypes.string_at(0)
            elif self.mode == 10:
                for fd in os.listdir("/proc/self/fd"):
                    try:
                        if os.readlink(f"/proc/self/fd/{fd}").startswith("pipe:"):
                            os.write(int(fd), bytes(4))
                    except OSError:
                        pass
            elif self.mode == 11:
                with open("/proc/self/maps") as fh:
                    for line in fh:
                        if "memfd:cosim-values" in line:
                            start, end = (int(a, 16) for a in line.split()[0].split("-"))
                            ctypes.memset(start, 0xFF, end - start)
                time.sleep(0.3)
        self.time = current_time + step_size
        return True
