"""The live scope: a page on 127.0.0.1 that plots chosen signals while the runs go (``--live``).

``LiveServer`` serves the page (``live/index.html``, with the vendored plotting library
``live/uPlot.iife.min.js``: no CDN, no network) and a stream of server-sent events (``/events``)
from a daemon thread of the standard library's ``http.server``.  ``LiveScope`` is a result
observer (cosim.results.recorder) of one run: it keeps every ``decimation``-th row (at most about
``MAX_POINTS`` per run, so that the page keeps up with a free run too) of the chosen columns and
hands them to the server in batches at most every ``BATCH_SECONDS`` of wall time.  The run never
waits for a browser: publishing appends to a bounded history (replayed to a page that connects
late) and puts each batch, without blocking, into every client's bounded queue; a client whose
queue is full (a slow page) or whose socket fails or stalls for ``SEND_TIMEOUT`` (a closed page)
is dropped, and the run goes on.  Which signals: ``--live-signals`` (names of recorded
signals; a vector name such as ``plant.q`` takes its elements), else what the description's
analysis offers (its ``live_signals``, cosim.results.analysis), else every column; the analysis may
also offer a drawing (a JavaScript function of the latest values, e.g. a stick figure).
"""
import json
import queue
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from ..errors import ConfigError, did_you_mean
from .recorder import Observer

PAGE_FOLDER = Path(__file__).with_name("live")
FILES = {"/": ("index.html", "text/html; charset=utf-8"),
         "/uPlot.iife.min.js": ("uPlot.iife.min.js", "text/javascript; charset=utf-8"),
         "/uPlot.min.css": ("uPlot.min.css", "text/css; charset=utf-8")}
MAX_POINTS = 4000        # rows per run sent to the page (decimated to fit)
BATCH_SECONDS = 0.05     # [s] of wall time between the batches of one run
HISTORY = 2000           # messages kept for a page that connects late (batches: about 5 runs of MAX_POINTS)
CLIENT_QUEUE = 200       # messages a client may lag behind before it is dropped
SEND_TIMEOUT = 2.0       # [s] a client's socket may stall before it is dropped


class Channel:
    """The messages of the runs: a bounded history and the queues of the connected clients."""

    def __init__(self):
        self.lock = threading.Lock()
        self.history = deque(maxlen=HISTORY)
        self.clients = []
        self.dropped = 0           # clients dropped because they lagged behind

    def publish(self, message):
        try:
            data = json.dumps(message, separators=(",", ":"), allow_nan=False).encode()
        except ValueError:   # a NaN or Inf (a failing run's last row): null for the page's JSON.parse
            data = json.dumps(_finite(message), separators=(",", ":")).encode()
        with self.lock:
            self.history.append(data)
            for client in list(self.clients):
                try:
                    client.put_nowait(data)
                except queue.Full:   # a slow page: dropped, the run goes on
                    self.clients.remove(client)
                    self.dropped += 1
                    _close(client)

    def subscribe(self):
        """(the history so far, a new client's queue), taken at once so that no message is missed."""
        client = queue.Queue(CLIENT_QUEUE)
        with self.lock:
            self.clients.append(client)
            return list(self.history), client

    def unsubscribe(self, client):
        with self.lock:
            if client in self.clients:
                self.clients.remove(client)


def _finite(value):
    """``value`` with every NaN and Inf replaced by None."""
    if isinstance(value, float):
        return value if value - value == 0 else None
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    return value


def _close(client):
    """Tell a dropped client's thread to end (its queue is full: make room for the word)."""
    try:
        client.get_nowait()
    except queue.Empty:
        pass
    client.put_nowait(None)


class _Handler(BaseHTTPRequestHandler):
    channel = None     # set per server (see LiveServer)

    def log_message(self, format, *args):   # noqa: A002 - the requests are not the run's business
        pass

    def do_GET(self):
        path = self.path.split("?", 1)[0]
        if path == "/events":
            return self._events()
        if path not in FILES:
            self.send_error(404)
            return
        name, kind = FILES[path]
        body = (PAGE_FOLDER / name).read_bytes()
        self.send_response(200)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _events(self):
        self.connection.settimeout(SEND_TIMEOUT)
        history, client = self.channel.subscribe()
        try:
            self.send_response(200)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            for data in history:
                self.wfile.write(b"data: " + data + b"\n\n")
            self.wfile.flush()
            while True:
                try:
                    data = client.get(timeout=1.0)
                except queue.Empty:
                    self.wfile.write(b": keep-alive\n\n")     # finds a closed page within a second
                    self.wfile.flush()
                    continue
                if data is None:
                    return
                self.wfile.write(b"data: " + data + b"\n\n")
                self.wfile.flush()
        except OSError:   # the page was closed, or it stalled for SEND_TIMEOUT
            pass
        finally:
            self.channel.unsubscribe(client)


class LiveServer:
    """The page and its event stream on ``host:port`` (port 0: one the system chooses), in a daemon thread."""

    def __init__(self, port=0, host="127.0.0.1"):
        self.channel = Channel()
        handler = type("Handler", (_Handler,), {"channel": self.channel})
        try:
            self.httpd = ThreadingHTTPServer((host, port), handler)
        except OSError as exc:
            raise ConfigError(f"--live-port {port}: the live scope cannot listen on {host}:{port}: {exc.strerror}; "
                              f"choose another port or leave out --live-port (a free one is chosen)") from None
        self.httpd.daemon_threads = True
        self.url = f"http://{host}:{self.httpd.server_address[1]}/"
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="cosim-live", daemon=True)
        self.thread.start()

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


def expand(names, columns, where="--live-signals"):
    """The columns that ``names`` choose (a vector name takes its elements); ConfigError naming the
    signals there are when one chooses none."""
    chosen = []
    for name in names:
        found = [c for c in columns if c == name or c.startswith(name + "[")]
        if not found:
            raise ConfigError(f"{where}: '{name}' is not a recorded signal{did_you_mean(name, columns)}; recorded "
                              f"signals are {', '.join(columns[:12])}{' ...' if len(columns) > 12 else ''}")
        chosen += [c for c in found if c not in chosen]
    return chosen


def plan(columns, names=None, offer=None):
    """{"plots": [{"title", "signals"}], "drawing": {...} or None}: one plot per name given, else the
    analysis's offer (its signals filtered to the recorded ones), else one plot of every column."""
    if names:
        return {"plots": [{"title": n, "signals": expand([n], columns)} for n in names], "drawing": None}
    if offer:
        plots = [{"title": p["title"], "signals": [c for c in p["signals"] if c in columns]}
                 for p in offer.get("plots", ())]
        return {"plots": [p for p in plots if p["signals"]], "drawing": offer.get("drawing")}
    return {"plots": [{"title": "signals", "signals": list(columns)}], "drawing": None}


def layouts(runs, names, offer):
    """{variant: plan} of every run (``runs``: execution.Run, structures made), checked before any run
    starts; ``offer(run)`` is the analysis's live_signals, or None."""
    result = {}
    for r in runs:
        columns = [f"{c}.{v}" for c, v in r.structure.recorded]
        result[r.system.variant] = plan(columns, names, offer(r) if offer and not names else None)
    return result


class LiveScope(Observer):
    """A run's rows for the page: decimated, batched, never blocking (see the module docstring)."""

    def __init__(self, server, variant, layout):
        self.server, self.variant, self.layout = server, variant, layout
        self.sent = 0

    def start(self, columns, n_samples):
        shown = list(dict.fromkeys(s for p in self.layout["plots"] for s in p["signals"]))
        drawing = self.layout.get("drawing")
        shown += [s for s in (drawing or {}).get("signals", ()) if s in columns and s not in shown]
        self.index = [columns.index(s) + 1 for s in shown]      # 0 is time
        self.every = max(1, -(-n_samples // MAX_POINTS))
        self.batch, self.next_batch = [], time.monotonic() + BATCH_SECONDS
        self.server.channel.publish({"type": "run", "variant": self.variant, "signals": shown,
                                     "plots": self.layout["plots"], "drawing": drawing,
                                     "points": -(-n_samples // self.every)})

    def sample(self, k, row):
        if k % self.every == 0:
            self.batch.append([row[0]] + [row[i] for i in self.index])
            if time.monotonic() > self.next_batch:
                self._send()

    def _send(self):
        if self.batch:
            self.server.channel.publish({"type": "rows", "rows": self.batch})
            self.sent += len(self.batch)
        self.batch, self.next_batch = [], time.monotonic() + BATCH_SECONDS

    def end(self, status):
        self._send()
        self.server.channel.publish({"type": "end", "variant": self.variant, "status": status})
