"""Paced runs (cosim.run.pacing) and the live scope (cosim.results.live).

Pacing is checked against the wall clock only where the clock gives a bound that load cannot
break (a paced run is never faster than its deadlines) or as a ratio of two runs of one sitting
with a tolerance that a loaded 2-core machine keeps; the waiting logic itself against a fake
clock (hypothesis).  The live page is loaded in headless Chromium during a run.
"""
import json
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.description import config
from cosim.results import live
from cosim.results.recorder import MemoryRecorder
from cosim.run import execution, pacing, step_loop

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from errorfmus.cosimerr_harness import command, env  # noqa: E402
from support import headless_chromium  # noqa: E402
from support.headless_chromium import CHROMIUM  # noqa: E402

NATIVE = ROOT / "examples" / "native_plant.json"


def run(real_time=None, stop=0.5, python=False, **experiment):
    """(rows, RunResult, wall [s]) of NDO-PD of the native-plant system."""
    system = config.load(NATIVE).system("NDO-PD", {"stop": stop, "real_time": real_time, **experiment})
    recorder, r = MemoryRecorder(), execution.Run(system)
    t = time.monotonic()
    if python:
        with step_loop.python_loop():
            result = r.execute([recorder])
    else:
        result = r.execute([recorder])
    return recorder.rows, result, time.monotonic() - t


@pytest.fixture(scope="module")
def free():
    return run()


@pytest.mark.parametrize("python", [False, True], ids=["compiled loop", "python loop"])
def test_a_paced_run_takes_its_wall_time_and_gives_the_free_run_s_results(free, python):
    """0.5 s at factor 1 and at factor 2: never faster than the deadlines, the report consistent with the
    wall measured here, and every value bit for bit the free run's. (How close to the deadlines a run keeps
    depends on the machine's load: the benchmark measures it; the deadlines themselves are tested exactly
    against a fake clock below.)"""
    (rows1, res1, wall1), (rows2, res2, wall2) = run(1.0, python=python), run(2.0, python=python)
    assert rows1 == free[0] and rows2 == free[0]
    for res, wall, factor in ((res1, wall1, 1.0), (res2, wall2, 2.0)):
        report = res.pacing
        assert res.status == "ok" and report["factor"] == factor and report["steps"] == 500
        assert report["wall"] >= 0.5 / factor - 1e-3            # the last deadline is waited for
        assert report["wall"] <= wall                            # the paced part is within the whole run
        assert report["achieved"] == pytest.approx(0.5 / report["wall"])
        assert 0 <= report["p50"] <= report["p99"] <= report["max"] <= report["wall"]


def test_a_free_run_has_no_pacing_report(free):
    assert free[1].pacing is None


class FakeClock:
    """time.monotonic and time.sleep of pacing, with steps that take given times."""

    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        assert seconds > 0
        self.now += seconds


@settings(max_examples=60, deadline=None)
@given(factor=st.sampled_from([0.5, 1.0, 2.0, 10.0]),
       costs=st.lists(st.floats(0.0, 0.05), min_size=1, max_size=40))
def test_deadlines_are_absolute_and_lateness_is_what_the_clock_says(factor, costs):
    """Steps of random cost against a fake clock: each point waits for t0 + (t_k - start) / F (no drift
    from earlier waits), its lateness is the time past that deadline at release, overruns are the late
    points, and the run's wall is the last deadline or later."""
    clock = FakeClock()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pacing.time, "monotonic", clock.monotonic)
        mp.setattr(pacing.time, "sleep", clock.sleep)
        _check_deadlines(clock, factor, costs)


def _check_deadlines(clock, factor, costs):
    exp = config.Experiment(stop=0.01 * len(costs), step=0.01, real_time=factor)
    pacer = pacing.Pacer(exp)
    pacer.begin()
    late = 0
    for k, cost in enumerate(costs, 1):
        clock.now += cost
        arrival, deadline = clock.now, 100.0 + exp.time(k) / factor
        assert not pacer.reach(k)
        assert clock.now == pytest.approx(max(arrival, deadline), abs=1e-12)
        assert pacer.lateness[k] == pytest.approx(max(0.0, arrival - deadline), abs=1e-12)
        late += arrival >= deadline
    pacer.end(len(costs))
    report = pacer.report()
    assert report["overruns"] == late
    assert report["wall"] >= exp.stop / factor - 1e-12
    assert report["max"] == pytest.approx(max(pacer.lateness))


def test_the_fail_policy_fails_past_the_limit_only(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(pacing.time, "monotonic", clock.monotonic)
    monkeypatch.setattr(pacing.time, "sleep", clock.sleep)
    pacer = pacing.Pacer(config.Experiment(stop=1.0, step=0.1, real_time=1.0, overrun="fail", max_lateness=0.05))
    pacer.begin()
    clock.now += 0.14
    assert not pacer.reach(1)             # 40 ms late: within the limit
    clock.now += 0.12
    assert pacer.reach(2)                 # 60 ms late
    assert "t = 0.2 s was reached 60 ms late, more than max_lateness = 50 ms" in str(pacer.too_late(2))


# --- the live scope ------------------------------------------------------------------------------------
def test_a_client_that_does_not_read_is_dropped_and_publishing_never_blocks():
    channel = live.Channel()
    history, client = channel.subscribe()
    for i in range(live.CLIENT_QUEUE + 50):
        channel.publish({"type": "rows", "rows": [[i, float(i)]]})
    assert channel.clients == [] and channel.dropped == 1
    assert len(channel.history) == live.CLIENT_QUEUE + 50
    drained = []
    while True:
        try:
            drained.append(client.get_nowait())
        except queue.Empty:
            break
    assert drained[-1] is None          # the word that ends the client's thread


def test_non_finite_values_reach_the_page_as_null():
    channel = live.Channel()
    channel.publish({"type": "rows", "rows": [[0.0, float("nan"), float("inf"), 1.5]]})
    assert json.loads(channel.history[-1]) == {"type": "rows", "rows": [[0.0, None, None, 1.5]]}


def test_a_page_that_connects_late_gets_the_history_and_a_closed_one_is_let_go():
    server = live.LiveServer()
    try:
        scope = live.LiveScope(server, "v", live.plan(["a.x", "a.y[1]", "a.y[2]"], ["a.y"]))
        scope.start(["a.x", "a.y[1]", "a.y[2]"], 3)
        for k in range(3):
            scope.sample(k, [0.1 * k, 1.0, 2.0 + k, 3.0])
        scope.end("ok")
        with urllib.request.urlopen(server.url + "events", timeout=5) as stream:
            messages = []
            while len(messages) < 3:
                line = stream.readline()
                if line.startswith(b"data: "):
                    messages.append(json.loads(line[6:]))
        assert messages[0]["signals"] == ["a.y[1]", "a.y[2]"]
        assert messages[1] == {"type": "rows", "rows": [[0.0, 2.0, 3.0], [0.1, 3.0, 3.0], [0.2, 4.0, 3.0]]}
        assert messages[2] == {"type": "end", "variant": "v", "status": "ok"}
        with socket.create_connection(("127.0.0.1", server.httpd.server_address[1])) as s:
            s.sendall(b"GET /events HTTP/1.0\r\n\r\n")   # and closed at once
        deadline = time.monotonic() + 5
        while server.channel.clients and time.monotonic() < deadline:
            server.channel.publish({"type": "rows", "rows": []})
            time.sleep(0.05)
        assert server.channel.clients == []
    finally:
        server.close()


def test_the_paper_s_analysis_offers_its_plots_and_the_arm():
    system = config.load(ROOT / "paper.json").system("NDO-PD", {"stop": 0.01})
    offer = live.layouts([execution.Run(system)], None, lambda r: _paper_offer(r))["NDO-PD"]
    titles = [p["title"] for p in offer["plots"]]
    assert titles[:2] == ["joint 1: plant.q[1] and trajectory.qd[1] [rad]", "joint 2: plant.q[2] and trajectory.qd[2] [rad]"]
    assert offer["plots"][3]["signals"] == ["observer.f_hat[1]", "plant.tau_f[1]", "observer.f_hat[2]", "plant.tau_f[2]"]
    assert "[1.0, 0.8]" in offer["drawing"]["source"]        # l1, l2 of paper.json


def _paper_offer(run):
    from cosim.results import analysis

    selected = analysis.select(run.system and config.load(ROOT / "paper.json").data["analysis"], "paper.json")
    return selected.plugin.live_signals(selected.settings, run)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (Debian's package chromium; .ci/run installs it)")
def test_the_live_page_plots_the_run_in_a_browser_and_changes_no_result(tmp_path):
    """The paper's NDO-PD, 2 s paced at factor 0.5 with --live; headless Chromium, driven over its DevTools
    pipe, loads the page during the run; once the page shows the run's end, its counter of received samples
    is read from the DOM (every sample of the run) and a screenshot taken; the CSV is the free run's, byte
    for byte."""
    SAMPLES = 2001                                       # t = 0, 0.001, ..., 2 s
    free_out, live_out = tmp_path / "free", tmp_path / "live"
    base = [ROOT / "paper.json", "-v", "NDO-PD", "--stop", "2", "-q", "--no-figures"]
    # at half of real time the run lasts 4 s: Chromium, slow to start on a loaded machine, is started
    # first, the master while it starts (both take 1-3 s there), and the page connects while the run goes (a
    # page that connects after the master ended has nothing to read; at load 8 the page was connected 1 s
    # after the master printed the page's address); the free run goes meanwhile
    with headless_chromium.Browser(tempfile.mkdtemp(dir=tmp_path)) as browser:
        p = subprocess.Popen(command(*base, "-o", live_out, "--real-time", "0.5", "--live"), stderr=subprocess.PIPE,
                             stdout=subprocess.DEVNULL, text=True, env=env())
        free = None
        try:
            browser.call("Browser.getVersion", session=False)   # the browser is up and answers
            url = p.stderr.readline().split("live scope: ")[1].strip()
            browser.open(url)
            free = subprocess.Popen(command(*base, "-o", free_out), stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, text=True, env=env())
            ended = browser.wait_for("document.getElementById('connection').textContent.startsWith('disconnected')",
                                     timeout=120)       # the run's end came, then its closed stream
            p.communicate(timeout=120)
            browser.wait_for(f"document.getElementById('received').textContent === '{SAMPLES}'", timeout=5)
            shown = browser.evaluate("Object.fromEntries(['received', 'variant', 'status']"
                                     ".map(id => [id, document.getElementById(id).textContent]))")
            browser.screenshot(tmp_path / "live.png")
            _, free_stderr = free.communicate(timeout=120)
        finally:
            for child in (p, free):
                if child is not None:
                    child.kill()
                    child.wait()
    assert p.returncode == 0
    assert ended
    assert shown == {"received": str(SAMPLES), "variant": "NDO-PD", "status": "ok"}
    assert (tmp_path / "live.png").stat().st_size > 10_000
    assert free.returncode == 0, free_stderr
    assert (free_out / "NDO-PD.csv").read_bytes() == (live_out / "NDO-PD.csv").read_bytes()


def test_fmi3_blocks_paced_give_the_free_run_s_results():
    """The paper's study with FMI 3.0 blocks (Python-stepped ports), 0.2 s paced at factor 2."""
    path = ROOT / "examples" / "paper_fmi3.json"
    rows = {}
    for factor in (None, 2.0):
        recorder = MemoryRecorder()
        result = execution.Run(config.load(path).system("NDO-PD", {"stop": 0.2, "real_time": factor})).execute([recorder])
        assert result.status == "ok" and (result.pacing is None) == (factor is None)
        rows[factor] = recorder.rows
    assert rows[2.0] == rows[None] and len(rows[None]) == 201


def test_sweeps_and_ensembles_run_free_and_say_so(tmp_path, capsys):
    """A sweep of a paced description: its runs are not paced (real_time cleared, a warning), and the run
    ids are those of the unpaced description (pacing changes no result)."""
    from cosim import sweep

    ids = []
    for experiment in ({"stop": 0.01}, {"stop": 0.01, "real_time": 1.0, "overrun": "fail"}):
        path = tmp_path / f"sweep{len(ids)}.json"
        path.write_text(json.dumps({"system": str(ROOT / "paper.json"), "variants": ["NDO-PD"],
                                    "experiment": experiment,
                                    "parameters": {"plant.mu_c": {"grid": [5.0, 10.0]}}}))
        plan = sweep.make_plan(sweep.load(path))
        assert plan.bases["NDO-PD"].experiment.real_time is None
        ids.append([r.run_id for r in plan.runs])
    assert ids[0] == ids[1]
    assert "warning: NDO-PD: real time (experiment.real_time) is ignored by sweeps and ensembles" in \
           capsys.readouterr().err
