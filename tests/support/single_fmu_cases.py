"""The one-FMU runs that tests/test_single_fmu.py compares with fmpy.simulate_fmu: one owner for their settings.

Each case is an FMU (made by the tests' builders: fmus.build, tests/conformance, tests/errorfmus,
tests/fmi3_fmus), the keywords of ``cosim.simulate`` and those of ``fmpy.simulate_fmu`` that ask for
the same run, the tests' bound, and how the rows line up (fmpy recorded every step, ours every
``every``-th row).  tests/test_single_fmu.py asserts the bound; studies/single_fmu_check.py measures
the differences (and adds the input-table runs of tests/test_input_tables.py and the flawed FMUs of
tests/test_errors_model_checks.py) for docs/interop.md.
"""
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_FMUS = {}


def _built(name):
    from fmus import build

    return build.ensure_built([name])[name]


def _conformance(name):
    from conformance.build import fmu

    return fmu(name)


def _edited(xml):
    """The conformance CS FMU with its modelDescription edited by ``xml`` (into ``folder``)."""
    def make(folder, stem):
        from errorfmus.cosimerr_builder import rewrite

        return rewrite(_conformance("cs"), Path(folder) / f"{stem}.fmu", xml=xml)
    return make


def _error_fmu(stem, identifier):
    def make(folder, _stem):
        import pytest
        from errorfmus.cosimerr_builder import build_c

        path = build_c(stem, identifier)
        if path is None:
            pytest.skip("no C compiler")
        return path
    return make


def _fmi3(folder, stem):
    from fmi3_fmus.build import fmu

    return fmu()


#: FMU name -> make(folder, name) -> its path (built once per process by the builders; an edit into folder)
FMUS = {
    "native_plant": lambda folder, stem: _built("native_plant"),
    "trajectory": lambda folder, stem: _built("trajectory"),
    "conformance_cs": lambda folder, stem: _conformance("cs"),
    "conformance_me": lambda folder, stem: _conformance("me"),
    "conformance_cs_step_zero": _edited(lambda t: t.replace('stepSize="0.1"', 'stepSize="0"')),
    "conformance_cs_no_default_experiment": _edited(
        lambda t: t.replace('<DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>', "")),
    "cosimerr_warning": _error_fmu("cosimerr_warning", "CosimErrWarning"),
    "cosimerr_guid_check": _error_fmu("cosimerr_guid_check", "CosimErrGuidCheck"),
    "fmi3_types": _fmi3,
    "cosimerr_inputs": _error_fmu("cosimerr_inputs", "CosimErrInputs"),
}


@dataclass(frozen=True)
class Case:
    """One FMU run by ``cosim.simulate(path, **ours)`` and ``fmpy.simulate_fmu(path, **fmpy)``."""
    fmu: str                           # a key of FMUS
    ours: dict
    fmpy: object                       # the keywords, or a functools.partial(path) -> fmpy's result
    every: int = 1                     # ours's rows are fmpy's every every-th
    rtol: float = 1e-12                # the bound the test asserts, per value
    atol: float = 1e-15
    inputs: tuple = None               # (columns [(name, numpy dtype)], rows): ours's CSV, fmpy's input array
    why: str = field(default="", compare=False)   # why the bound is wider than the default


CASES = {
    "native_plant_cs": Case("native_plant",
                            {"stop": 0.2, "step": 1e-3, "output_interval": 1e-2, "parameters": {"tau[1]": "2.5"}},
                            {"stop_time": 0.2, "output_interval": 1e-3, "start_values": {"tau[1]": 2.5}}, every=10),
    "native_plant_me": Case("native_plant",
                            {"stop": 0.5, "step": 1e-2, "interface": "model-exchange", "tolerance": 1e-8,
                             "parameters": {"tau[2]": -1.0}},
                            {"stop_time": 0.5, "output_interval": 1e-2, "fmi_type": "ModelExchange",
                             "relative_tolerance": 1e-8, "start_values": {"tau[2]": -1.0}},
                            rtol=1e-6, atol=1e-9, why="CVODE both, restarted where each master restarts it"),
    "trajectory": Case("trajectory", {"stop": 1.0, "output_interval": 0.05},
                       {"stop_time": 1.0, "output_interval": 1e-3}, every=50),
    "conformance_cs": Case("conformance_cs", {}, {}, atol=2e-7,
                           why="its RK4 sub-steps: ceil(h / dt) on fmpy's t_k+1 - t_k"),
    "conformance_me": Case("conformance_me", {"tolerance": 1e-6}, {"relative_tolerance": 1e-6}),
    "step_size_zero": Case("conformance_cs_step_zero", {"record": ["y", "n", "b", "s"]},
                           {"output_interval": 0.002, "output": ["y", "n", "b", "s"]}),
    "no_default_experiment": Case("conformance_cs_no_default_experiment", {"record": ["n", "y"]},
                                  {"output": ["n", "y"]}),
    "cosimerr_warning": Case("cosimerr_warning", {"stop": 1.0, "step": 0.1},
                             {"stop_time": 1.0, "output_interval": 0.1}),
    "cosimerr_guid_check": Case("cosimerr_guid_check", {"stop": 1.0, "step": 0.1},
                                {"stop_time": 1.0, "output_interval": 0.1}),
    "fmi3_types": Case("fmi3_types", {"parameters": {"a": "2"}}, {"start_values": {"a": 2.0}}),
    "input_ramp": Case("conformance_cs", {"record": ["y"]}, {"output": ["y"]},
                       inputs=([("u", float)], [(0.0, 0.0), (1.0, 1.0)])),
}


def write_inputs(path, columns, rows):
    """The CSV of an input table (``time`` first, each value's repr) for cosim.simulate and fmusim."""
    path = Path(path)
    path.write_text("\n".join([",".join(["time"] + [n for n, _ in columns])] + [",".join(map(repr, r)) for r in rows])
                    + "\n", encoding="utf-8")
    return path


def input_array(columns, rows):
    """fmpy's ``input=``: a structured array, each column of its input's type."""
    return np.array([tuple(t(v) for (_, t), v in zip([("time", float)] + list(columns), r)) for r in rows],
                    dtype=[("time", float)] + list(columns))


def fmu(case, folder):
    """The FMU of a case (an edited copy is written into ``folder``)."""
    return FMUS[case.fmu](folder, case.fmu)


def run(name, folder, quiet=True):
    """(ours, fmpy's, the FMU's path) of CASES[name]: the two structured arrays of the same run; ``folder``
    takes the edited FMUs and the input CSV.  ``quiet``: the master's warnings are silenced."""
    case = CASES[name]
    return run_case(case, fmu(case, folder), folder, name, quiet)


def run_case(case, path, folder, name, quiet=True):
    """``run`` for any Case and its FMU's path."""
    import fmpy

    import cosim

    ours = dict(case.ours)
    if case.inputs is not None:
        ours["inputs"] = write_inputs(Path(folder) / f"{name}_in.csv", *case.inputs)
    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore")
        mine = cosim.simulate(path, **ours)
    if callable(case.fmpy):
        return mine, case.fmpy(path), path
    theirs = dict(case.fmpy)
    if case.inputs is not None:
        theirs["input"] = input_array(*case.inputs)
    return mine, fmpy.simulate_fmu(str(path), **theirs), path


def fmpy_column(ref, name):
    """fmpy's column of our column ``name`` (an FMI 3.0 array element ``y[2]``, ``M[2,1]``: fmpy keeps the array,
    row-major), or None when fmpy has none."""
    if name in ref.dtype.names:
        return ref[name]
    base, _, index = name.partition("[")
    if base not in ref.dtype.names or not index:
        return None
    values = ref[base].reshape(len(ref), -1)
    i = [int(k) - 1 for k in index.rstrip("]").split(",")]
    shape = ref[base].shape[1:]
    return values[:, i[0] if len(i) == 1 else i[0] * shape[-1] + i[1]]
