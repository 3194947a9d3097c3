"""One progress line on stderr, for a run's steps (the master) and a study's runs (the sweep).

On a terminal the line is redrawn at most every 0.2 s; into a file or a pipe only the final
line is written, so logs get one line per run or study instead of a stream of redraws.
"""
import sys
import time

BAR = 30


class ProgressLine:
    def __init__(self, label, total, stream=None, enabled=True):
        self.label, self.total = label, max(total, 1)
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.live = enabled and getattr(self.stream, "isatty", lambda: False)()
        self.t0 = time.perf_counter()
        self._last = 0.0

    @property
    def elapsed(self):
        return time.perf_counter() - self.t0

    def update(self, done, detail=""):
        """Redraw with ``done`` of ``total`` finished (throttled; nothing unless on a terminal)."""
        now = time.perf_counter()
        if not self.live or now - self._last < 0.2:
            return
        self._last = now
        share = min(done / self.total, 1.0)
        self._write(f"\r{self.label:>12s} [{'#' * int(BAR * share):<{BAR}s}] {100 * share:5.1f}%  {detail}  "
                    f"{now - self.t0:6.1f} s wall")

    def end(self, text):
        """The final line: the label and ``text``."""
        if self.enabled:
            self._write(f"\r{self.label:>12s} {text}" + " " * 40 + "\n")

    def _write(self, text):
        self.stream.write(text)
        self.stream.flush()
