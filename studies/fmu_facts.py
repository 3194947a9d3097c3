"""docs/fmus.md's figures: the size of each FMU's serialized state, and the observer's largest stable RK4 sub-step.

``measure_states``: the four paper FMUs (FMI 2.0) and the FMI 3.0 plant, each instantiated by fmpy with its
default parameters, initialized and stepped 10 times by 1 ms; the length of ``serializeFMUState`` (JSON).
Seconds (the FMUs of build/, built if missing).  The sub-step comes from docs/data/arm-properties.json.
"""
from fmus.build import FMI3, ensure_built

from .arm_properties import RK4_REAL_LIMIT

STATE_FMUS = ("trajectory", "plant", "observer", "controller", "plant" + FMI3)
STEPS, STEP = 10, 1e-3


def measure_states():
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    sizes = {}
    for name, path in ensure_built(list(STATE_FMUS)).items():
        md = read_model_description(str(path))
        fmi3 = md.fmiVersion.startswith("3")
        fmu = (FMU3Slave if fmi3 else FMU2Slave)(guid=md.guid, unzipDirectory=extract(str(path)),
                                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        if not fmi3:
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(STEPS):
            fmu.doStep(k * STEP, STEP)
        state = fmu.getFMUState()
        sizes[name] = len(fmu.serializeFMUState(state))
        fmu.freeFMUState(state)
        fmu.terminate()
        fmu.freeInstance()
    return {"steps": STEPS, "step": STEP, "bytes": sizes}


def render_states(data):
    sizes = data["bytes"]
    fmi2 = [sizes[n] for n in STATE_FMUS if not n.endswith(FMI3)]
    each = ", ".join(f"{n.replace(FMI3, ' (FMI 3.0)')} {b / 1000:.2f} kB" for n, b in sizes.items())
    return (f"Serialized FMU states are JSON, {min(fmi2) / 1000:.1f} to {max(fmi2) / 1000:.1f} kB per FMU after "
            f"{data['steps']} steps with the default parameters: {each}.")


def render_substep(arm_properties):
    """The observer's sub-step limit h_s < 2.785 lambda_min(M) / r for the paper's arm and gain."""
    paper = arm_properties["paper"]
    limit = RK4_REAL_LIMIT * paper["lambda_min"] / paper["r"]
    return (f"The RK4 sub-steps are stable for h_s below {int(limit * 1e3)} ms at the default parameters: the fastest "
            f"mode r/lambda_min(M) = {paper['r']:g}/{paper['lambda_min']:.2f} 1/s (lambda_min over random poses, "
            f"docs/data/arm-properties.json) times h_s must stay below RK4's {RK4_REAL_LIMIT:.3f}.")
