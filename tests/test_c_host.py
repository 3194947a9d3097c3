"""Our FMUs in a host that is not Python: tests/fmu_host.c (driven by support/c_host.py).

The host loads each FMU's binary with dlopen(RTLD_NOW | RTLD_LOCAL) in an empty environment (as
``env -i``) and runs the paper loop with its own Gauss-Seidel wiring; the first second of every
variant must be our master's CSV (the session's paper study) bit for bit.  The binary is
fmus/pyloader, which finds a Python and then runs pythonfmu's binary (docs/interop.md).  Also here:
load/unload cycles and repeated runs (the exit crash), steps from a worker thread, a missing or
wrong Python (one message, a NULL instance), another Python named by FMU_PYTHONHOME, and Python hosts,
which keep their own interpreter: no second libpython, also where Python is linked into the program.
The FMI 3.0 builds (pythonfmu3, array ports) run in the same host through fmi3Get/SetFloat64 arrays.
"""
import ast
import shutil
import struct
import subprocess
import sys
import sysconfig
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conftest import read_rows
from fmus import toolchain
from fmus.build import FMI3
from fmus.pyloader import runtime
from support import c_host

PYTHON_FMUS = ["trajectory", "plant", "observer", "controller"]
VARIANTS = ["NDO-NTSMC", "NTSMC", "NDO-PD"]
NOT_FOUND = "/nonexistent/python"     # the prefix a loader is built for, to play a machine without it
PAPER_FMI3 = "examples/paper_fmi3.json"   # paper.json with the FMI 3.0 blocks
DEBIAN = Path("/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    exe = c_host.build_host(tmp_path_factory.mktemp("c_host"))
    if exe is None:
        pytest.skip("no C compiler: the C host cannot be built")
    if loader_not_found(tmp_path_factory) is None:
        pytest.skip("fmus/pyloader cannot be built here (no Python headers): the FMUs keep pythonfmu's binary")
    return exe


_LOADER_NOT_FOUND = {}


def loader_not_found(tmp_path_factory):
    """fmus/pyloader (FMI 2.0) built for the prefix NOT_FOUND, as on a machine without the Python that built the
    FMUs, once per session (None where it cannot be built): the host fixture's probe whether the loader builds
    here at all is the loader of the moved copies (test_no_python.py and test_self_contained.py import ``host``)."""
    if "loader" not in _LOADER_NOT_FOUND:
        _LOADER_NOT_FOUND["loader"] = toolchain.build_pyloader(tmp_path_factory.mktemp("probe") / "loader.so",
                                                               home=NOT_FOUND)[0]
    return _LOADER_NOT_FOUND["loader"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Our FMUs extracted: {name: (unzip dir, model description)}, the native plant as 'native_plant'."""
    names = PYTHON_FMUS + ([] if toolchain.compiler() is None else ["native_plant"])
    return c_host.extract_fmus(names, tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="module")
def fmus3(tmp_path_factory):
    """The FMI 3.0 builds of our Python FMUs extracted, under the component names: {name: (unzip dir, md)}."""
    extracted = c_host.extract_fmus([n + FMI3 for n in PYTHON_FMUS], tmp_path_factory.mktemp("fmus3"))
    return {name[:-len(FMI3)]: found for name, found in extracted.items()}


def moved_copies(fmus, folder, fmi=2, loader=None):
    """Copies of ``fmus`` built without a runtime (--no-runtime), as on a machine without the Python that
    built them: their loader (``loader``, else built here) looks for it in NOT_FOUND."""
    if loader is None:
        loader, _ = toolchain.build_pyloader(folder / "loader.so", home=NOT_FOUND, fmi=fmi)
    copies = {}
    for name in PYTHON_FMUS:
        d, md = fmus[name]
        shutil.copytree(d, folder / name, ignore=shutil.ignore_patterns("python"))   # resources/python
        shutil.copyfile(loader, folder / name / "binaries" / c_host.platform(md) / f"{md.coSimulation.modelIdentifier}.so")
        copies[name] = (folder / name, md)
    return copies


@pytest.fixture(scope="module")
def moved(fmus, tmp_path_factory):
    return moved_copies(fmus, tmp_path_factory.mktemp("moved"), loader=loader_not_found(tmp_path_factory))


def master_rows(paper_study, variant, n):
    done, out = paper_study
    assert done.returncode == 0, done.stderr[-2000:]
    columns, rows = read_rows(out / f"{variant}.csv")
    return columns, rows[:n]


def assert_bit_for_bit(stdout, columns, expected):
    """The host's rows equal ``expected`` (columns by name), every double to the bit."""
    names, rows = c_host.rows(stdout)
    order = [names.index(c) for c in columns]
    assert len(rows) == len(expected)
    bits = [[struct.pack("<d", row[i]) for i in order] for row in rows]
    assert bits == [[struct.pack("<d", x) for x in row] for row in expected]


def plan(tmp_path, fmus, variant="NDO-NTSMC", stop=1.0, study="paper.json", **swap):
    return c_host.write_plan(tmp_path / "plan.txt", variant, {**fmus, **{k: fmus[v] for k, v in swap.items()}}, stop,
                             study=study)


@pytest.mark.parametrize("variant", VARIANTS)
def test_paper_loop_in_a_c_host_with_an_empty_environment(host, fmus, paper_study, tmp_path, variant):
    done = c_host.run(host, plan(tmp_path, fmus, variant))
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, variant, 1001))


def test_native_plant_in_the_c_host(host, fmus, paper_study, tmp_path):
    if "native_plant" not in fmus:
        pytest.skip("no C compiler: the native FMUs cannot be built")
    done = c_host.run(host, plan(tmp_path, fmus, plant="native_plant"))
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-NTSMC", 1001))   # native = Python plant


def test_steps_from_a_worker_thread(host, fmus, paper_study, tmp_path):
    done = c_host.run(host, plan(tmp_path, fmus, "NDO-PD"), "--thread", "worker")
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-PD", 1001))


def test_ten_load_unload_cycles_in_one_process(host, fmus, paper_study, tmp_path):
    """Each cycle loads, runs (0.1 s), frees and unloads all four FMUs; every cycle gives the same rows."""
    done = c_host.run(host, plan(tmp_path, fmus, stop=0.1), "--cycles", "10", "--thread", "worker")
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-NTSMC", 101))


@pytest.mark.slow
def test_fifty_process_runs_all_exit_cleanly(host, fmus, tmp_path):
    """pythonfmu's interpreter holder, destroyed twice at exit, used to abort ('free(): corrupted ...').
    Slow: every C host run of this file checks the same clean exit once; this repeats it 50 times."""
    path = plan(tmp_path, fmus, stop=0.01)
    with ThreadPoolExecutor(2) as pool:     # two at a time: CI has two cores
        runs = list(pool.map(lambda _: c_host.run(host, path, "--print", "last"), range(50)))
    assert [r.returncode for r in runs] == [0] * 50, next(r.stderr for r in runs if r.returncode)[-2000:]
    assert len({r.stdout for r in runs}) == 1 and not any(r.stderr for r in runs)


@pytest.mark.slow     # valgrind: 10-20 s each; the clean exit itself is checked by every C host run here
@pytest.mark.parametrize("fmi", [2, 3])
def test_no_invalid_memory_access_up_to_exit(host, fmus, fmus3, tmp_path, fmi):
    """valgrind over two short load/run/unload cycles stepped by worker threads (whose thread states
    are released when they exit), and the exit: with pythonfmu's binary alone, its interpreter holder
    is released again at exit after its static destructor freed it (pythonfmu issues 228, 229; valgrind
    reported 3 invalid reads in finalizePythonInterpreter from _dl_fini in such a run; with pythonfmu3's
    binary alone and the FMI 3.0 blocks, 2)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    path = plan(tmp_path, fmus, stop=0.002) if fmi == 2 else plan(tmp_path, fmus3, stop=0.002, study=PAPER_FMI3)
    suppressions = Path(__file__).parent / "support" / "valgrind_ld.supp"      # ld.so's own, named there
    done = subprocess.run([valgrind, "-q", "--error-exitcode=9", f"--suppressions={suppressions}", str(host), str(path),
                           "--print", "none", "--cycles", "2", "--thread", "worker"], capture_output=True, text=True,
                          env={}, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]


def expect_no_python(done, *words, instantiate="fmi2Instantiate"):
    """One log message naming what was looked for, a NULL instance, an orderly exit."""
    assert done.returncode == 3, (done.returncode, done.stderr)
    assert f"trajectory: {instantiate} failed" in done.stderr and "Fatal Python" not in done.stderr
    message = next(line for line in done.stderr.splitlines() if "logStatusError" in line)
    for word in words:
        assert word in message, message
    return message


def test_no_python_where_the_fmus_were_built(host, moved, tmp_path):
    done = c_host.run(host, plan(tmp_path, moved, stop=0.01))
    message = expect_no_python(done, "no usable Python", f"looked for {NOT_FOUND}/lib/libpython3.11.so.1.0",
                               "set FMU_PYTHONHOME")
    print(message)


def fake_prefix(folder, kind):
    """A prefix that is not a usable CPython 3.11."""
    lib = folder / "lib"
    lib.mkdir(parents=True)
    if kind == "other version":
        (lib / "libpython3.12.so.1.0").write_bytes(b"")
    elif kind == "no standard library":
        (lib / "libpython3.11.so.1.0").symlink_to(Path(sysconfig.get_config_var("LIBDIR")) / "libpython3.11.so.1.0")
    elif kind == "not a library":
        (lib / "libpython3.11.so.1.0").write_bytes(b"not an ELF file")
        (lib / "python3.11").mkdir()
        (lib / "python3.11" / "os.py").write_text("")
    return folder


@pytest.mark.parametrize("kind, words", [
    ("missing", ["FMU_PYTHONHOME is", "looked for"]),
    ("other version", ["libpython3.12.so.1.0, which is not CPython 3.11"]),
    ("no standard library", ["but no standard library", "python3.11/os.py"]),
    ("not a library", ["cannot load", "libpython3.11.so.1.0"]),
])
def test_a_wrong_python_setting_is_one_message(host, fmus, tmp_path, kind, words):
    if kind == "no standard library" and not (Path(sysconfig.get_config_var("LIBDIR")) / "libpython3.11.so.1.0").exists():
        pytest.skip("this Python has no shared libpython")
    home = tmp_path / "missing" if kind == "missing" else fake_prefix(tmp_path / "prefix", kind)
    done = c_host.run(host, plan(tmp_path, fmus, stop=0.01), env={"FMU_PYTHONHOME": str(home)})
    expect_no_python(done, str(home), *words)


def test_another_python_named_by_one_setting(host, moved, paper_study, tmp_path):
    """On a machine without the building Python, FMU_PYTHONHOME names another CPython 3.11 (Debian's)."""
    if sys.base_prefix == "/usr" or not DEBIAN.exists() or not Path("/usr/lib/python3.11/os.py").exists():
        pytest.skip("no second CPython 3.11 (Debian's libpython3.11) on this machine")
    done = c_host.run(host, plan(tmp_path, moved, "NDO-PD"), env={"FMU_PYTHONHOME": "/usr"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-PD", 1001))


def mapped(stderr):
    return sorted({str(Path(line.split(" ", 1)[1]).resolve()) for line in stderr.splitlines() if line.startswith("mapped: ")})


def test_one_libpython_in_a_host_without_python(host, fmus, tmp_path):
    """The first FMU's runtime (a self-contained build), or without one the building Python's libpython."""
    done = c_host.run(host, plan(tmp_path, fmus, stop=0.01), "--maps")
    assert done.returncode == 0, done.stderr[-3000:]
    bundled = fmus["trajectory"][0] / runtime.FOLDER / "lib" / runtime.SONAME
    own = [Path(sys.base_prefix) / d / sysconfig.get_config_var("INSTSONAME")
           for d in ("lib", f"lib/{sysconfig.get_config_var('MULTIARCH')}", "lib64")]
    building = str(next(p for p in own if p.exists()).resolve())
    assert mapped(done.stderr) == [str(bundled.resolve()) if bundled.exists() else building]
    without = {**fmus, "trajectory": (tmp_path / "trajectory", fmus["trajectory"][1])}   # the first: no runtime
    shutil.copytree(fmus["trajectory"][0], without["trajectory"][0], ignore=shutil.ignore_patterns("python"))
    done = c_host.run(host, plan(tmp_path, without, stop=0.01), "--maps")
    assert done.returncode == 0, done.stderr[-3000:]
    assert mapped(done.stderr) == [building]      # the later FMUs' runtimes join it: no second libpython


def test_a_libpython_the_host_loaded_privately_is_used(host, fmus, paper_study, tmp_path):
    """A libpython loaded with local symbols (as by a plugin of the host) is the one the FMUs run on:
    given global symbols and initialized, not loaded a second time from the building Python."""
    if sys.base_prefix == "/usr" or not DEBIAN.exists():
        pytest.skip("no second CPython 3.11 (Debian's libpython3.11) on this machine")
    done = c_host.run(host, plan(tmp_path, fmus, "NDO-PD"), "--preload", str(DEBIAN), "--maps")
    assert done.returncode == 0, done.stderr[-3000:]
    assert mapped(done.stderr) == [str(DEBIAN.resolve())]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-PD", 1001))


# --- Python hosts keep their interpreter -----------------------------------------------------------
CTYPES_HOST = """
import ctypes, sys
folder, identifier, guid, vr = sys.argv[1], sys.argv[2], sys.argv[3].encode(), int(sys.argv[4])
lib = ctypes.CDLL(f"{folder}/binaries/linux64/{identifier}.so")
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("environment", ctypes.c_void_p)]
libc = ctypes.CDLL(None)
log = LOGGER(lambda env, name, status, category, message: print(message.decode(), file=sys.stderr))
callbacks = Callbacks(log, ctypes.cast(libc.calloc, ctypes.c_void_p), ctypes.cast(libc.free, ctypes.c_void_p))
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = ctypes.c_void_p(lib.fmi2Instantiate(b"t", 1, guid, f"file://{folder}/resources".encode(),
                                        ctypes.byref(callbacks), 0, 0))
assert c.value, "fmi2Instantiate failed"
d = ctypes.c_double
assert lib.fmi2SetupExperiment(c, 0, d(0), d(0), 0, d(0)) == 0
assert lib.fmi2EnterInitializationMode(c) == 0 and lib.fmi2ExitInitializationMode(c) == 0
for k in range(10):
    assert lib.fmi2DoStep(c, d(k * 1e-3), d(1e-3), 1) == 0
value = (ctypes.c_double * 1)()
assert lib.fmi2GetReal(c, (ctypes.c_uint * 1)(vr), 1, value) == 0
lib.fmi2FreeInstance(c)
print(repr(value[0]))
print(sorted({line.split()[-1] for line in open("/proc/self/maps") if "/libpython3" in line}))
"""


def run_in(python, fmus):
    d, md = fmus["trajectory"]
    vr = next(v.valueReference for v in md.modelVariables if v.name == "qd[1]")
    done = subprocess.run([python, "-c", CTYPES_HOST, str(d), md.coSimulation.modelIdentifier, md.guid, str(vr)],
                          capture_output=True, text=True, timeout=120, env={})
    assert done.returncode == 0, done.stderr[-3000:]
    value, maps = done.stdout.splitlines()
    return float(value), sorted(str(Path(m).resolve()) for m in ast.literal_eval(maps))


def test_python_hosts_keep_their_interpreter(host, fmus):
    """This Python (libpython shared) and Debian's python3.11 (the interpreter linked into the program):
    the FMU runs on the host's interpreter, and no libpython is loaded besides the host's own."""
    value, maps = run_in(sys.executable, fmus)
    own = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    assert maps == ([str(own.resolve())] if sysconfig.get_config_var("Py_ENABLE_SHARED") else [])
    static = Path("/usr/bin/python3.11")
    if not static.exists() or "libpython" in subprocess.run(["ldd", str(static)], capture_output=True, text=True).stdout:
        pytest.skip("no statically linked python3.11 at /usr/bin")
    assert run_in(str(static), fmus) == (value, [])


def test_pythonfmus_binaries_ship_unchanged(fmus):
    """The loader is the Linux binary; pythonfmu's Linux and Windows binaries are in the FMU as pythonfmu ships them."""
    from importlib.metadata import distribution      # not ``import pythonfmu``: an FMU's copy may be on sys.path

    shipped = Path(distribution("pythonfmu").locate_file("pythonfmu")) / "resources" / "binaries"
    for name in PYTHON_FMUS:
        d, md = fmus[name]
        linux = d / "binaries" / "linux64"
        assert sorted(p.name for p in linux.iterdir()) == sorted([f"{md.coSimulation.modelIdentifier}.so",
                                                                 toolchain.PYTHONFMU_BINARY])
        assert (linux / toolchain.PYTHONFMU_BINARY).read_bytes() == (shipped / "linux64" / "libpythonfmu-export.so").read_bytes()
        assert (d / "binaries" / "win64" / f"{md.coSimulation.modelIdentifier}.dll").read_bytes() == \
               (shipped / "win64" / "pythonfmu-export.dll").read_bytes()


# --- the FMI 3.0 builds (pythonfmu3) ------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["NDO-NTSMC", "NTSMC"])
def test_fmi3_paper_loop_in_a_c_host_with_an_empty_environment(host, fmus3, paper_study, tmp_path, variant):
    """The master's CSV of paper_fmi3.json is paper.json's byte for byte (tests/test_fmi3_blocks.py)."""
    done = c_host.run(host, plan(tmp_path, fmus3, variant, stop=0.5, study=PAPER_FMI3))
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, variant, 501))


def test_fmi3_load_unload_cycles_stepped_by_a_worker_thread(host, fmus3, paper_study, tmp_path):
    done = c_host.run(host, plan(tmp_path, fmus3, "NDO-PD", stop=0.1, study=PAPER_FMI3), "--cycles", "5",
                      "--thread", "worker")
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-PD", 101))


def test_fmi3_no_python_where_the_fmus_were_built(host, fmus3, tmp_path):
    """fmi3InstantiateCoSimulation logs what was looked for through the FMI 3.0 log callback, returns NULL."""
    (tmp_path / "moved").mkdir()
    moved3 = moved_copies(fmus3, tmp_path / "moved", fmi=3)
    done = c_host.run(host, plan(tmp_path, moved3, stop=0.01, study=PAPER_FMI3))
    expect_no_python(done, "no usable Python", f"looked for {NOT_FOUND}/lib/libpython3.11.so.1.0",
                     "set FMU_PYTHONHOME", instantiate="fmi3InstantiateCoSimulation")


def test_fmi2_and_fmi3_blocks_in_one_c_host_share_one_python(host, fmus, fmus3, paper_study, tmp_path):
    """examples/mixed_fmi2_fmi3.json (trajectory and observer FMI 3.0, plant and controller FMI 2.0): both
    fronts run on the one interpreter the first of them started."""
    mixed = {**fmus, "trajectory": fmus3["trajectory"], "observer": fmus3["observer"]}
    done = c_host.run(host, plan(tmp_path, mixed, stop=0.5, study="examples/mixed_fmi2_fmi3.json"), "--maps")
    assert done.returncode == 0, done.stderr[-3000:]
    assert_bit_for_bit(done.stdout, *master_rows(paper_study, "NDO-NTSMC", 501))
    assert len(mapped(done.stderr)) == 1


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_front_exports_what_pythonfmus_binary_exports(fmus, fmus3, fmi):
    """Every function of pythonfmu's (pythonfmu3's) binary (nm -D), no more; that binary ships beside it
    unchanged.  pythonfmu3 0.3.4 exports all 75 functions of fmi3FunctionTypes.h, pythonfmu 0.7 the 34 of
    FMI 2.0 co-simulation."""
    from fmus.pyloader.forwarding import exported

    shipped, prefix = toolchain.pythonfmu_binary(fmi), f"fmi{fmi}"
    for name in PYTHON_FMUS:
        d, md = (fmus if fmi == 2 else fmus3)[name]
        linux = d / "binaries" / c_host.platform(md)
        assert exported(linux / f"{md.coSimulation.modelIdentifier}.so", prefix) == exported(shipped, prefix)
        assert (linux / toolchain.PYTHONFMU_BINARY).read_bytes() == shipped.read_bytes()
    assert len(exported(shipped, prefix)) == {2: 34, 3: 75}[fmi]
