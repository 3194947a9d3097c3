"""The native plants' win64 binaries (fmus/build_native.py, mingw-w64) in a Windows host, under wine.

The C host tests/fmu_host.c, compiled for Windows by mingw-w64 (tests/support/win32/dlfcn.h puts its
dlopen over LoadLibrary), loads binaries/win64/*.dll of both native plants and runs them open loop,
10 s with constant torques through dozens of stick-slip changes; the same host compiled for Linux runs
binaries/linux64/*.so of the same FMUs.  The two must agree within RELATIVE: not bit for bit, because the
Windows build's sin and cos (mingw-w64's runtime, linked into the DLL) round differently from glibc's in
the last bit for a small share of arguments; the open loop keeps such a difference at that size (the
closed NTSMC loop would not, docs/interop.md).  Slow: wine sets up a fresh prefix (hundreds of MB, tens
of seconds); skipped with the reason where mingw-w64 or wine is missing.
"""
import os
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description

from fmus import build_native, toolchain
from fmus.build import ensure_built
from support import c_host

pytestmark = pytest.mark.slow
WINE = shutil.which("wine")
#: |win64 - linux64| <= RELATIVE * max(1, |linux64|) for every recorded value.
RELATIVE = 1e-12
#: Start values of both plants (value references of fmus/shared/plant_interface.py; the renamed plant's
#: speeds are in deg/s): torques, joint 1's start speed, three RK4 substeps.
START = {"native_plant": [("real", 0, 40.0), ("real", 1, -15.0), ("real", 21, 3.0), ("int", 23, 3)],
         "native_plant_deg": [("real", 0, 40.0), ("real", 1, -15.0), ("real", 21, 171.88733853924697), ("int", 23, 3)]}


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """(the Linux host, the Windows host .exe)."""
    if toolchain.compiler() is None:
        pytest.skip("no C compiler: the native plants cannot be built")
    if shutil.which(build_native.WIN64_CC) is None:
        pytest.skip(f"no {build_native.WIN64_CC} (Debian: apt-get install gcc-mingw-w64-x86-64)")
    if WINE is None:
        pytest.skip("no wine (Debian: apt-get install wine wine64)")
    folder = tmp_path_factory.mktemp("hosts")
    exe = folder / "fmu_host.exe"
    subprocess.run([build_native.WIN64_CC, "-std=c99", "-O2", "-Wall", "-static",
                    "-I", str(c_host.ROOT / "tests" / "support" / "win32"), "-I", str(toolchain.fmi_headers()),
                    str(c_host.SOURCE), "-o", str(exe), "-lpthread"], check=True)
    return c_host.build_host(folder), exe


def plan(path, extracted, platform, extension):
    lines = []
    for name, (folder, md) in extracted.items():
        model_id = md.coSimulation.modelIdentifier
        lines.append(f"fmu {name} {folder} {folder / 'binaries' / platform / (model_id + extension)} {md.guid}")
        lines += [f"set {name} {kind} {vr} {value!r}" for kind, vr, value in START[name]]
        lines += [f"out {name} {v.valueReference} {name}.{v.name}" for v in md.modelVariables if v.causality == "output"]
    lines += [f"order {' '.join(extracted)}", "run 0.0 10.0 0.001"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_win64_binaries_run_under_wine_like_the_linux_ones(hosts, tmp_path):
    linux_host, windows_host = hosts
    paths = ensure_built(list(START))
    extracted = {}
    for name, fmu in paths.items():
        with zipfile.ZipFile(fmu) as zf:
            dlls = [n for n in zf.namelist() if n.startswith(f"binaries/{build_native.WIN64}/")]
            if not dlls:
                pytest.skip(f"{fmu} has no win64 binary (built before mingw-w64 was installed): "
                            f"python -m fmus.build --force {name}")
            zf.extractall(tmp_path / name)
        extracted[name] = (tmp_path / name, read_model_description(str(fmu)))
    linux = c_host.run(linux_host, plan(tmp_path / "linux.txt", extracted, "linux64", ".so"))
    assert linux.returncode == 0, linux.stderr
    prefix = tmp_path / "wineprefix"
    env = {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
    try:
        windows = subprocess.run([WINE, str(windows_host), str(plan(tmp_path / "win.txt", extracted, "win64", ".dll"))],
                                 capture_output=True, text=True, env=env, timeout=600)
    finally:   # the wineserver of this prefix, which outlives the program by a few seconds
        subprocess.run([shutil.which("wineserver") or "wineserver", "-k"], env=env, capture_output=True, timeout=60)
        shutil.rmtree(prefix, ignore_errors=True)
    assert windows.returncode == 0, windows.stderr[-2000:]
    columns, rows = c_host.rows(linux.stdout)
    win_columns, win_rows = c_host.rows(windows.stdout.replace("\r", ""))
    assert win_columns == columns and len(win_rows) == len(rows) == 10001 and rows[-1][0] == 10.0
    worst = max(abs(w - x) / max(1.0, abs(x)) for a, b in zip(rows, win_rows) for x, w in zip(a, b))
    same = sum(a == b for a, b in zip(rows, win_rows))
    dq2 = [r[columns.index("native_plant.dq[2]")] for r in rows]
    changes = sum(1 for a, b in zip(dq2, dq2[1:]) if a * b < 0.0 or (a != 0.0) != (b != 0.0))
    print(f"win64 under wine vs linux64: {same} of {len(rows)} rows bit for bit, max relative difference "
          f"{worst:.3g}; {changes} friction mode changes of joint 2")
    assert changes >= 3
    assert worst <= RELATIVE
