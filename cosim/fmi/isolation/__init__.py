"""Components whose FMU runs in a process of its own, as libcosim's and Ecos' proxy FMUs do.

An FMU that crashes (a segfault, abort() or exit() inside an FMI call) or hangs then takes
only its own process with it: the master names the component, the call and the time, and
writes every completed step.  ``component`` makes the component of one system member, in this
process or in its own; ``cosim.fmi.isolation.proxy`` is the master's side, ``cosim.fmi.isolation.host``
the FMU's process, ``cosim.fmi.isolation.protocol`` the wire between them, ``cosim.fmi.isolation.shared``
the values of steps in memory both map.
"""
from ..factory import make_component


def component(name, fmu_file, spec=None, isolated=False, timeout=None, deadline=None, shared=None):
    """The component of one system member: in its own process when ``isolated`` (``timeout`` per call,
    and the ``time.monotonic()`` ``deadline`` of the run, bound every call then; values through the
    shared-memory library at the path ``shared``, if given: cosim.fmi.isolation.shared)."""
    if isolated:
        from .proxy import ProcessComponent

        return ProcessComponent(name, fmu_file, spec, timeout, deadline, shared=shared)
    return make_component(name, fmu_file, spec)   # a binary that cannot load: cosim.fmi.fmi2_cs.binary_failure
