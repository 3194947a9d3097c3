"""Flawed model descriptions (cosim.fmi.model_checks): warnings that name the FMI rule, or refusal.

The flaws are modelDescription rewrites of the C test FMU cosimerr_inputs, each with exactly one
flaw that tool exports of the Reference-FMUs 0.0.1 era carry (an Integer declared continuous, a
calculated variable with a start value).  Such an FMU runs, with a warning naming the rule and the
variable, and gives what fmpy.simulate_fmu gives it (with validate=False: fmpy's own validation
refuses it); ``--strict`` or ``"strict": true`` refuses it (exit 3).  A flaw that makes the FMU
unusable (a variable name given twice) is refused either way.  The catalogue is docs/errors.md.
"""
import numpy as np
import pytest
from errorfmus import cosimerr_builder
from errorfmus.cosimerr_harness import main, run_cli
from test_input_tables import OUTPUTS, fmpy_run, ours, system

from fmus import toolchain

FMU_ERROR = 3
pytestmark = pytest.mark.skipif(toolchain.compiler() is None, reason="no C compiler for the C test FMU")
FLAWS = {
    "integer_continuous": (lambda x: x.replace('name="n" valueReference="0" causality="input" variability="discrete"',
                                               'name="n" valueReference="0" causality="input" variability="continuous"'),
                           ('The variable "n" (line 10) is of type Integer and must have variability != "continuous" '
                            '(FMI 2.0 section 2.2.7, FMI 3.0 section 2.4.7.4: only a Real (Float32, Float64) variable '
                            'may be continuous)')),
    "calculated_with_start": (lambda x: x.replace('initial="calculated"><Real/>', 'initial="calculated"><Real start='
                                                  '"0.5"/>', 1),
                              ('The variable "y_u" (line 12) has initial="calculated" but provides a start value '
                               '(FMI 2.0.2 section 2.2.7: a variable with initial="calculated" has no start value); '
                               'the start value is not used')),
}


@pytest.fixture(scope="module")
def good():
    return cosimerr_builder.build_c("cosimerr_inputs", "CosimErrInputs")


def flawed(good, tmp_path, flaw):
    return cosimerr_builder.rewrite(good, tmp_path / f"{flaw}.fmu", xml=FLAWS[flaw][0])


@pytest.mark.parametrize("flaw", FLAWS)
def test_flawed_fmu_runs_with_a_warning_as_in_fmpy(capsys, tmp_path, good, flaw):
    """The warning names the variable and the rule; the outputs are fmpy's (validate=False) bit for bit."""
    fmu = flawed(good, tmp_path, flaw)
    got, _, err = ours(capsys, system(tmp_path, fmu, "jacobi"))
    assert f"warning: component 'dut': {FLAWS[flaw][1]}" in err, err
    ref = fmpy_run(fmu, validate=False)
    for v in OUTPUTS[:-1]:
        assert np.array_equal(got[v], ref[v].astype(float)), v
    with pytest.raises(Exception, match="validate"):     # fmpy's own default refuses it
        fmpy_run(fmu)


@pytest.mark.parametrize("flaw", FLAWS)
def test_strict_refuses_a_flawed_fmu(capsys, tmp_path, good, flaw):
    code, _, err = main(capsys, system(tmp_path, flawed(good, tmp_path, flaw), "jacobi"), "--validate", "--strict")
    assert code == FMU_ERROR, err
    assert "the model description is invalid (fmpy validation); the component is strict" in err
    assert FLAWS[flaw][1].split(" (")[0] in err


def test_strict_component_key_refuses_a_flawed_fmu(tmp_path, good):
    """``"strict": true`` on the component, in a child process (exit code, no traceback)."""
    path = system(tmp_path, flawed(good, tmp_path, "integer_continuous"), "jacobi")
    path.write_text(path.read_text().replace('"fmu": ', '"strict": true, "fmu": '))
    code, _, err = run_cli(path, "--validate")
    assert code == FMU_ERROR and "component 'dut'" in err and "the component is strict" in err, err


def test_variable_name_given_twice_is_refused(capsys, tmp_path, good):
    """Which variable a name means is a guess: an error without --strict too."""
    fmu = cosimerr_builder.rewrite(good, tmp_path / "twice.fmu", xml=lambda x: x.replace('name="y_ud"', 'name="y_u"'))
    code, _, err = main(capsys, system(tmp_path, fmu, "jacobi"), "--validate")
    assert code == FMU_ERROR, err
    assert 'the model description is invalid (fmpy validation)' in err
    assert 'The variable name "y_u" (line 13) is not unique.' in err
