"""Which component class runs a system member: its FMU's FMI version and the interface the
description chooses ("interface"), or the one the FMU has (co-simulation first)."""
from ..errors import FmuError
from .fmi2_cs import FMI2CoSimulation


def component_class(fmi, model_exchange):
    """The class of a member of FMI version ``fmi`` through the interface it uses; all but FMI 2.0
    co-simulation imported on first use (start-up, issue 26)."""
    if fmi == 3:
        from .fmi3 import FMI3CoSimulation, FMI3ModelExchange

        return FMI3ModelExchange if model_exchange else FMI3CoSimulation
    if model_exchange:
        from .fmi2_me import FMI2ModelExchange

        return FMI2ModelExchange
    return FMI2CoSimulation


def uses_model_exchange(fmu_file, spec=None):
    return getattr(spec, "interface", None) == "model-exchange" or fmu_file.md.coSimulation is None


def tolerance(fmu_file, spec):
    """The relative tolerance a member runs with, and where it comes from.  Co-simulation: the
    description's, else the FMU's DefaultExperiment tolerance (what its exporter intended; fmpy does the
    same), else none (toleranceDefined = false, as fmpy).  Model exchange: CVODE's (cosim.fmi.fmi2_me)."""
    if uses_model_exchange(fmu_file, spec):
        from .fmi2_me import DEFAULT_TOLERANCE

        return (spec.tolerance, "description") if spec.tolerance else (DEFAULT_TOLERANCE, "CVODE's default")
    if spec.tolerance is not None:
        return spec.tolerance, "description"
    experiment = fmu_file.md.defaultExperiment
    if experiment is not None and experiment.tolerance is not None:
        return float(experiment.tolerance), "the FMU's DefaultExperiment"
    return None, "none: the FMU declares no default"


def make_component(name, fmu_file, spec=None):
    """The component for one system member: model exchange when the FMU has no co-simulation
    interface or the description asks for it ("interface": "model-exchange")."""
    interface = getattr(spec, "interface", None)
    if interface == "co-simulation" and fmu_file.md.coSimulation is None:
        raise FmuError(f"component '{name}': the description asks for co-simulation, but {fmu_file.path} has "
                       f"no CoSimulation interface; remove \"interface\" to integrate it as model exchange")
    if uses_model_exchange(fmu_file, spec):
        if fmu_file.md.modelExchange is None:
            raise FmuError(f"component '{name}': the description asks for model exchange, but {fmu_file.path} "
                           f"has no ModelExchange interface; remove \"interface\" to use co-simulation")
        return component_class(fmu_file.fmi, True)(name, fmu_file, tolerance=getattr(spec, "tolerance", None))
    return component_class(fmu_file.fmi, False)(name, fmu_file)


def can_save_state(fmu_file, spec=None):
    """Whether the interface this member runs through can save and restore its state."""
    interface = fmu_file.md.modelExchange if uses_model_exchange(fmu_file, spec) else fmu_file.md.coSimulation
    return bool(interface is not None and interface.canGetAndSetFMUstate)
