"""FMI 2.0 plumbing shared by our pythonfmu slaves (fmi3_support is FMI 3.0's, with pythonfmu3).

pythonfmu 0.7 writes no units, no output dependencies and no InitialUnknowns, and saves only
registered variables in an FMU state.  ``ArmSlave`` adds all three (the first two with
fmi_xml.complete, the state with slave_common), so that every FMU passes ``fmpy validate`` and
a master sees the true direct feedthrough of each output.
"""
import sys
from _thread import get_ident

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import fmi_xml
from .slave_common import SlaveCommon

PARAMETER = Fmi2Causality.parameter
INPUT = Fmi2Causality.input
OUTPUT = Fmi2Causality.output
CAUSALITY = Fmi2Causality          # by name: CAUSALITY["input"]
#: The dict that fmus/pyloader (fastcalls.c, REGISTRY) puts in ``sys``: while pythonfmu makes a slave on a
#: thread, the list under the thread's ident, which the slave appends itself to; pyloader then serves
#: fmi2GetReal, fmi2SetReal and fmi2DoStep by its ``_fast_calls``.
FAST_CALLS = "_pyloader_fast_calls"
NO_PLAN = object()                 # in ArmSlave._plans: no plan made yet for that list (None: pythonfmu's way)


class ArmSlave(SlaveCommon, Fmi2Slave):
    """Base of our FMUs: vector variables with units, true ModelStructure, complete FMU state."""

    ERROR = Fmi2Status.error
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._reads = {}     # value reference -> (reader of its vector, index, length) of every Real variable
        self._places = {}    # value reference -> (attribute, index, index) of every settable Real variable
        self._parameter_vrs = set()
        self._plans = {}     # (get or set, value references) -> the plan of that call, made on its first use
        made = getattr(sys, FAST_CALLS, {}).get(get_ident())   # fmus/pyloader, while pythonfmu makes us
        if isinstance(made, list):
            made.append(self)

    # --- variables -----------------------------------------------------------------------
    def scalar(self, name, causality, unit, description, integer=False):
        """Register the attribute ``name`` as an FMI variable (parameters are fixed)."""
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        if integer:
            variability = Fmi2Variability.fixed
        kind = Integer if integer else Real
        var = kind(name, causality=causality, variability=variability, description=description,
                   getter=lambda: getattr(self, name), setter=lambda v: self._set(name, v))
        self.register_variable(var)
        self._parameter(name, causality)
        if not integer:
            self._fast_access(var, (lambda: (getattr(self, name),), 0, 1), (name, None, None), causality)
        self._units[name] = unit

    def vector(self, name, causality, unit, description, values=None, size=None):
        """Register variables name[1] .. name[n] (structured naming): the list attribute ``name``,
        or an output of ``size`` elements computed on read by ``values()``, which returns them all."""
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        read = values or (lambda: getattr(self, name))
        n = size or len(getattr(self, name))
        self._parameter(name, causality)
        names = []
        for i in range(n):
            vname = f"{name}[{i + 1}]"
            setter = None if causality == OUTPUT else (lambda v, i=i: self._set_item(name, i, v))
            var = Real(vname, causality=causality, variability=variability, description=f"{description}, joint {i + 1}",
                       getter=lambda i=i: read()[i], setter=setter)
            self.register_variable(var, nested=False)
            self._fast_access(var, (read, i, n), (name, i, None) if setter else None, causality)
            self._units[vname] = unit
            names.append(vname)
        return names

    def matrix(self, name, causality, unit, description):
        """Register the list-of-rows attribute ``name`` as variables name[i,j]."""
        rows = getattr(self, name)
        self._parameter(name, causality)
        for i, row in enumerate(rows):
            for j in range(len(row)):
                vname = f"{name}[{i + 1},{j + 1}]"
                var = Real(vname, causality=causality, variability=Fmi2Variability.fixed,
                           description=f"{description}, element ({i + 1},{j + 1})",
                           getter=lambda i=i, j=j: getattr(self, name)[i][j],
                           setter=lambda v, i=i, j=j: self._set_matrix_item(name, i, j, v))
                self.register_variable(var, nested=False)
                self._fast_access(var, (lambda i=i: getattr(self, name)[i], j, len(row)), (name, i, j), causality)
                self._units[vname] = unit

    def _fast_access(self, var, read, place, causality):
        self._reads[var.value_reference] = read
        if place is not None:
            self._places[var.value_reference] = place
            if causality == PARAMETER:
                self._parameter_vrs.add(var.value_reference)

    # --- the FMI calls of every step: pythonfmu's get_real/set_real through one plan per call ----------
    def get_real(self, vrs):
        """As pythonfmu's (the same values in the same order), each vector read once per call: the
        plan of a list of value references is made on its first call and kept."""
        plan = self._plans.get(("get", *vrs), NO_PLAN)
        if plan is NO_PLAN:
            plan = self._plans[("get", *vrs)] = self._read_plan(vrs)
        if plan is None:   # a variable that is not ours or not Real: pythonfmu's way, with its error
            return super().get_real(vrs)
        values = []
        for read, indices, whole in plan:
            if whole:
                values += read()
            else:
                vector = read()
                values += [vector[i] for i in indices]
        return [float(v) for v in values]

    def _read_plan(self, vrs):
        """[(reader, indices, whether they are the whole vector in order)] of consecutive reads of one
        vector, or None when a variable is not ours."""
        reads = self._reads
        if any(vr not in reads for vr in vrs):
            return None
        plan = []
        for vr in vrs:
            read, i, n = reads[vr]
            if plan and plan[-1][0] is read:
                plan[-1][1].append(i)
            else:
                plan.append((read, [i], n))
        return [(read, tuple(indices), indices == list(range(n))) for read, indices, n in plan]

    def set_real(self, vrs, values):
        """As pythonfmu's setters one by one, but ``inputs_changed`` once per call: it recomputes from
        all current values, so once after the last value is the same as once after each.  Consecutive
        elements of one vector are set as one slice of its list."""
        write = self._plans.get(("set", *vrs), NO_PLAN)
        if write is NO_PLAN:
            write = self._plans[("set", *vrs)] = self._writer(vrs)
        if write is None or len(values) != len(vrs):
            return super().set_real(vrs, values)
        write(values)

    def _writer(self, vrs):
        """The function that sets ``values`` of ``vrs`` (one slice per run of vector elements), or None
        when a variable is not ours or not settable."""
        places = self._places
        if any(vr not in places for vr in vrs):
            return None
        writes = []
        for k, vr in enumerate(vrs):
            name, i, j = places[vr]
            if writes and j is None and i is not None and writes[-1][0] == name and writes[-1][2] is None \
                    and writes[-1][1] is not None and writes[-1][1] + writes[-1][4] == i:
                writes[-1][4] += 1
            else:
                writes.append([name, i, j, k, 1])
        writes = [tuple(w) for w in writes]
        parameters = any(vr in self._parameter_vrs for vr in vrs)

        def write(values):
            for name, i, j, k, m in writes:
                if i is None:
                    setattr(self, name, values[k])
                elif j is None:
                    getattr(self, name)[i:i + m] = values[k:k + m]
                else:
                    getattr(self, name)[i][j] = values[k]
            if parameters:
                self.parameters_changed()
            if writes:
                self.inputs_changed()
        return write

    def _fast_calls(self, kind, vrs):
        """The plan of fmus/pyloader's fast path (fastcalls.c) for fmi2GetReal (``kind`` "get") or
        fmi2SetReal ("set") of the value references ``vrs``, or for fmi2DoStep ("step", no references),
        which it then calls in place of pythonfmu's path (C++ calling get_real, set_real or do_step by
        name, with lists built per call): for get, ((reader, indices), ...), the values being
        reader()[i] for i in indices, part after part; for set, (writer,), where writer(values) is
        set_real(vrs, values); for step, (do_step, _replay).  None where pythonfmu's path must serve (a
        variable that is not ours, a subclass with its own get_real or set_real)."""
        if kind == "step":
            return self.do_step, self._replay
        if kind == "get" and type(self).get_real is ArmSlave.get_real:
            plan = self._read_plan(vrs)
            return None if plan is None else tuple((read, indices) for read, indices, _ in plan)
        if kind == "set" and type(self).set_real is ArmSlave.set_real:
            write = self._writer(vrs)
            return None if write is None else (write,)
        return None

    def _replay(self, outcome):
        """Have the next call of do_step return ``outcome``, or raise it (an exception), without
        stepping: how fmus/pyloader's fast path hands a step it made, and that did not simply succeed,
        to pythonfmu's binary, which then reports it as it reports its own."""
        def replayed(current_time, step_size):
            del self.do_step
            if isinstance(outcome, BaseException):
                raise outcome
            return outcome
        self.do_step = replayed

    def _set_item(self, name, i, value):
        getattr(self, name)[i] = value
        self._changed(name)

    def _set_matrix_item(self, name, i, j, value):
        getattr(self, name)[i][j] = value
        self._changed(name)

    def log(self, msg, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu hands the text to the host's logger as a printf format: escape its '%'."""
        super().log(str(msg).replace("%", "%%"), status, category, debug)

    # --- model description ---------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        return fmi_xml.complete(super().to_xml(model_options), self.vars.values(), self._units, self._dependencies)
