"""Start-up (issue 26): a command imports only what its run needs.  The figures (matplotlib), pandas,
dask, the live scope's web server, the input tables, the FMI 3.0 classes and model descriptions, xml.etree
(the SSP importer's; the FMI version of an FMU is read with expat), the isolation of components in processes
of their own (the supervisor's message for a child that died included) and model exchange are imported on
first use, and jsonschema only for a description not found valid before (cosim.description.valid_cache), lxml
and fmpy's validation only for an FMU's model description not read before (cosim.fmi.model_checks),
importlib.metadata only where the installed plug-ins changed (cosim.fmi.entry_points); these tests keep an
import at the top of a module from bringing them back silently (that the lazy paths still run:
tests/test_input_tables.py, test_fmi3.py, test_realtime.py, test_model_exchange.py, test_errors_isolation.py,
test_errors_crash.py, test_errors_model_checks.py)."""
import json
import os
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]

#: never imported by ``import cosim.master, cosim.command`` (the command's own modules; cosim.master alone is its
#: light entry point, which imports no FMU code: tests/test_errors_startup.py)
NOT_AT_IMPORT = ("pandas", "matplotlib", "dask", "distributed", "jsonschema", "http.server", "cosim.results.live",
                 "cosim.run.table_source", "cosim.fmi.fmi3", "cosim.fmi.fmi3_description", "cosim.sweep",
                 "cosim.description.ssp_import", "xml.etree.ElementTree")
#: never imported by a run of the paper's FMI 2.0 study without figures (xml.etree is: pythonfmu, in the FMUs, imports it)
NOT_IN_A_RUN = ("pandas", "matplotlib", "dask", "distributed", "http.server", "cosim.results.live",
                "cosim.run.table_source", "cosim.fmi.fmi3", "cosim.fmi.fmi3_description", "cosim.sweep",
                "cosim.description.ssp_import", "cosim.fmi.isolation.proxy", "cosim.fmi.isolation.shared",
                "cosim.fmi.isolation.protocol", "cosim.fmi.fmi2_me", "fmpy.validation",
                "hashlib")     # it loads OpenSSL (cosim.fmi.digest)
#: never imported by a run of one FMI 2.0 co-simulation FMU in C (the native plant), besides NOT_IN_A_RUN
NOT_IN_A_ONE_FMU_RUN = ("xml.etree.ElementTree", "jsonschema", "importlib.metadata", "email", "lxml")


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}


def test_import_of_the_master_leaves_out_what_a_run_imports_on_first_use():
    code = f"import json, sys, cosim.master, cosim.command; print(json.dumps(sorted(set({list(NOT_AT_IMPORT)!r}) & set(sys.modules))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert json.loads(out.stdout) == []
    # the check itself sees an import: the same probe after importing one of them names it
    code = code.replace("cosim.command;", "cosim.command, cosim.run.table_source;")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert json.loads(out.stdout) == ["cosim.run.table_source"]


def imported_by(args, tmp_path, env=None):
    """Every module a command imports (parent and the supervisor's child), from ``-X importtime``."""
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "cosim.master", *args, "-o", str(tmp_path)],
                          capture_output=True, text=True, env={**_env(), **(env or {})}, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {line.rsplit("|", 1)[1].strip() for line in proc.stderr.splitlines() if line.startswith("import time:")}


def test_a_run_of_the_paper_imports_no_figures_pandas_dask_or_fmi3(tmp_path):
    # --validate first (same interpreter, sys.path and cache): the run finds the description valid, the FMUs'
    # model descriptions read and the plug-ins known (cosim.description.valid_cache, cosim.fmi.model_checks,
    # cosim.fmi.entry_points), as every run after the first.  Both in a cache of their own: in the shared user
    # cache, other processes (the suite's other worker, other runs on the machine) add remembered checks
    # between the two commands and can push the paper's out (valid_cache.KEEP), so that jsonschema came back
    # in full runs on a busy machine only
    cache = {"COSIM_CACHE": str(tmp_path / "cache")}
    imported_by(["paper.json", "--validate", "-v", "NDO-NTSMC"], tmp_path / "v", cache)
    modules = imported_by(["paper.json", "-v", "NDO-NTSMC", "--stop", "0.002", "--no-figures", "-q"], tmp_path, cache)
    assert "cosim.run.execution" in modules and "fmpy" in modules      # the probe sees the run's imports
    assert sorted((set(NOT_IN_A_RUN) | {"jsonschema", "importlib.metadata", "email", "lxml"}) & modules) == []
    assert (tmp_path / "NDO-NTSMC.csv").exists()



def test_a_run_of_one_fmu_imports_no_xml_etree_fmi3_or_the_plug_ins_scan(tmp_path):
    from fmus.build import ensure_built

    fmu = str(ensure_built(["native_plant"])["native_plant"])
    imported_by([fmu, "--validate"], tmp_path / "v")      # its model description read before, as every run after the first
    modules = imported_by([fmu, "--stop", "0.002", "--step", "0.001", "-q"], tmp_path)
    assert "cosim.run.execution" in modules and "fmpy" in modules      # the probe sees the run's imports
    assert sorted(set(NOT_IN_A_RUN + NOT_IN_A_ONE_FMU_RUN) & modules) == []
    assert (tmp_path / "base.csv").exists()


def test_a_commands_imports_run_without_garbage_collection_and_its_body_with_it():
    """cosim.cli.start_command: no collection while a command imports; run_command collects again, the
    imported objects frozen out of its way; a process that is no command (a notebook) keeps its collector."""
    code = ("import gc, json, cosim.cli as cli\n"
            "plain = gc.isenabled()\n"
            "cli.is_command = lambda: True\n"
            "cli.start_command()\n"
            "during = gc.isenabled()\n"
            "seen = []\n"
            "code = cli.run_command(lambda args: seen.append([gc.isenabled(), gc.get_freeze_count() > 1000]) or 3, None)\n"
            "print(json.dumps([plain, during, seen, code, gc.isenabled()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert json.loads(out.stdout) == [True, False, [[True, True]], 3, True]



@settings(max_examples=20, deadline=None)
@given(st.binary(max_size=4096), st.sampled_from([0, 1, 63, 64, 65, 4096]))
def test_the_caches_sha256_is_hashlibs_on_both_sides_of_large(data, pad):
    """cosim.fmi.digest hashes small data with CPython's own SHA-256 and large data with hashlib's (OpenSSL):
    the same digest either way, so no cache key changes with the size of what it hashes."""
    import hashlib
    import io

    from cosim.fmi import digest

    for blob in (data + b"\0" * pad, data * 2, b"x" * (digest.LARGE - 1) + data[:1], data + b"y" * digest.LARGE):
        assert digest.sha256(blob) == hashlib.sha256(blob).hexdigest()
    assert digest.file_sha256(io.BytesIO(data)) == hashlib.sha256(data).hexdigest()
