"""Model-exchange FMUs as components: the master integrates them itself.

Many Modelica tools export FMI 2.0 model exchange only.  ``FMI2ModelExchange`` has the
interface of ``fmi2_cs.FMI2CoSimulation`` (the algorithms cannot tell the difference) and does one
communication step [t_k, t_k+1] like this:

  1. If an input changed since the last step, t_k is an event (the inputs are piecewise
     constant): event mode, event iteration (fmi2NewDiscreteStates until no new discrete states
     are needed), continuous-time mode.  A discrete input is set in event mode, as FMI 2.0
     requires; the plant of this project settles its friction modes here, as its co-simulation
     step does at the start of each sub-step.
  2. CVODE (SUNDIALS, through fmpy.sundials: BDF, Newton with a dense finite-difference
     Jacobian, relative tolerance ``tolerance``, absolute tolerance ``tolerance`` times the
     states' nominal values) integrates towards the grid point t_k+1 (exactly: never t_k + h,
     which can round off the grid) with root finding on the event indicators.  It is restarted
     only where the right-hand side jumped (an input changed, an event, a rollback): otherwise
     it keeps its history, and the error does not grow as the communication step shrinks.
  3. At a root, at a time event the FMU announced (CVODE's stop time is set there), and when
     fmi2CompletedIntegratorStep asks, the step stops there, does the event iteration and goes
     on.  A terminate request ends the run normally (errors.Terminated).
  4. At t_k+1 the outputs are read like those of a co-simulation FMU.
FMI 3.0 model exchange (cosim.fmi.fmi3) runs the same steps with its own names for the calls.

Why CVODE: it ships with fmpy (no extra dependency), it is the integrator of fmpy's own
model-exchange simulation, it locates roots of the event indicators exactly, and a variable
step with a tolerance keeps the results of an exported model independent of the
communication step (a fixed-step RK4 would only reproduce our co-simulation plant's own
discretization error).
"""
import ctypes
import math

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model

from ..errors import FmuError, SimulationError, Terminated
from .fmi2_cs import FMI2CoSimulation
from .value_types import REAL, TYPES

DEFAULT_TOLERANCE = 1e-8
MAX_EVENTS_PER_STEP = 1000
#: FMI callbacks run inside CVODE; an exception there cannot cross the C boundary, so it is
#: kept and CVODE is told to stop (return -1).
_STOP = -1


class FMI2ModelExchange(FMI2CoSimulation):
    """An FMI 2.0 model-exchange FMU stepped like a co-simulation component."""

    interface = "modelExchange"
    fmpy_class = FMU2Model
    discrete_update = "newDiscreteStates"      # the FMI calls whose names differ between versions
    derivatives = "getDerivatives"

    def __init__(self, name, fmu_file, tolerance=None, log_limit=200):
        super().__init__(name, fmu_file, log_limit)
        self.tolerance = tolerance or DEFAULT_TOLERANCE
        self.nx = self.md.numberOfContinuousStates
        self.nz = self.md.numberOfEventIndicators
        self.needs_completed_step = self.md.modelExchange.needsCompletedIntegratorStep
        self.discrete_inputs = {v.valueReference for v in self.variables.values()
                                if v.causality == "input" and TYPES[v.type] is REAL and v.variability == "discrete"}
        self.events = 0           # event iterations so far (communication points included)
        self.state_events = 0     # of which roots of the event indicators
        self.restarts = 0         # CVODE (re)starts
        self._solver = None
        self._error = None
        self._next_event = None   # a time event announced by the FMU
        self._mode = "instantiated"
        self._inputs = {}         # id(value references) -> the values set last
        self._jumped = True       # an input changed since the last step: t is an event
        self._restart = True      # CVODE must start afresh (inputs jumped, an event, a rollback)
        self._terminate = None    # a terminate request: ends the run at the next step (or now, mid-step)

    # --- inputs: a change is an event; a discrete one is set in event mode (FMI 2.0) ------------
    def set_real(self, vrs, values, n):
        self._set(REAL, vrs, values, n)

    def set_values(self, vtype, vrs, values, n):
        self._set(vtype, vrs, values, n)

    def _set(self, vtype, vrs, values, n):
        now = values[:]
        if self._inputs.get(id(vrs)) == now:
            return                            # unchanged: no jump, CVODE goes on
        self._inputs[id(vrs)] = now
        self._jumped = True
        if self._mode == "continuous" and (vtype is not REAL or any(vr in self.discrete_inputs for vr in vrs)):
            self._call("enterEventMode")
            self._mode = "event"
        super().set_values(vtype, vrs, values, n)

    # --- event mode --------------------------------------------------------------------------
    def _event_iteration(self, t):
        """Event mode at t: iterate fmi2NewDiscreteStates, then back to continuous-time mode."""
        if self._mode != "event":
            self._call("enterEventMode")
            self._mode = "event"
        self._discrete_states(t)
        self._call("enterContinuousTimeMode")
        self._mode = "continuous"
        self._restart = True

    def _discrete_states(self, t):
        for _ in range(MAX_EVENTS_PER_STEP):
            needed, terminate, _, _, defined, next_time = self._call(self.discrete_update)
            if terminate:
                self._terminate = Terminated(f"component '{self.name}' asked to end the simulation at t = {t:.9g} "
                                             f"s (fmi{self.fmi}{self.discrete_update[0].upper()}"
                                             f"{self.discrete_update[1:]}: terminateSimulation)")
            if not needed:
                self._next_event = next_time if defined else None
                self.events += 1
                return
        raise SimulationError(f"component '{self.name}': the event iteration at t = {t:.9g} s did not settle after "
                              f"{MAX_EVENTS_PER_STEP} rounds of {self.discrete_update}", list(self.messages))

    # --- life cycle ------------------------------------------------------------------------
    def instantiate(self, start, stop, logging=False, tolerance=None):
        super().instantiate(start, stop, logging, None)   # the tolerance is CVODE's, not the FMU's
        self.start, self.stop = start, stop
        self._mode = "instantiated"

    def enter_initialization(self):
        super().enter_initialization()
        self._mode = "initialization"

    def exit_initialization(self, start):
        self._call("exitInitializationMode", error=FmuError)
        self._mode = "event"
        self._discrete_states(start)            # the initial event iteration, still in event mode
        self._call("enterContinuousTimeMode", error=FmuError)
        self._mode = "continuous"
        self.time = start
        self._solver = self._make_solver(start)
        self._jumped = True                     # the first step starts with an event iteration

    def save_state(self):
        """The FMU state (a rollback repeats the step from it: with an event iteration and a fresh
        CVODE each time, so that every repetition computes the same)."""
        self._jumped = self._restart = True
        return super().save_state(), self._next_event, self.time

    def restore_state(self, state):
        super().restore_state(state[0])
        self._next_event, self.time = state[1], state[2]
        self._inputs.clear()                    # the FMU holds the inputs of the saved state again
        self._jumped = self._restart = True

    def free_state(self, state):
        super().free_state(state[0])

    def _make_solver(self, start):
        from fmpy.sundials import CVodeSolver

        component = self

        class Solver(CVodeSolver):
            """fmpy's CVODE wrapper whose callbacks stop CVODE when an FMI call fails."""

            def f(self, t, y, ydot, user_data):
                return component._guard(CVodeSolver.f, self, t, y, ydot, user_data)

            def g(self, t, y, gout, user_data):
                return component._guard(CVodeSolver.g, self, t, y, gout, user_data)

        slave = self.fmu
        solver = Solver(nx=self.nx, nz=self.nz, get_x=slave.getContinuousStates, set_x=slave.setContinuousStates,
                        get_dx=getattr(slave, self.derivatives), get_z=slave.getEventIndicators,
                        get_nominals=slave.getNominalsOfContinuousStates, set_time=slave.setTime, input=_NoInput(),
                        startTime=start, maxStep=(self.stop - start) / 50, relativeTolerance=self.tolerance,
                        maxNumSteps=100_000)
        _quiet(solver)
        return solver

    def _guard(self, function, *args):
        try:
            return function(*args)
        except FMICallException as exc:
            self._error = exc
            return _STOP

    def grid_end(self, t, h):
        """The end of the step [t, t+h]: the grid point t_0 + k h (never t + h rounded off it), or the
        stop time itself at the end, so that the FMU's time never slips from the master's grid."""
        end = t + h
        k = round((end - self.start) / h)
        on_grid = self.start + k * h
        if abs(on_grid - end) <= 4 * math.ulp(end):
            end = on_grid
        return self.stop if abs(self.stop - end) <= 4 * math.ulp(self.stop) else end

    def do_step(self, t, h):
        if self._terminate is not None:         # asked at the end of the last step, or at t_0
            raise self._terminate
        self.time = t
        end = self.grid_end(t, h)
        if self._jumped:                        # an input changed at t: an event
            self._call("setTime", t)
            self._event_iteration(t)
            self._jumped = False
        for _ in range(MAX_EVENTS_PER_STEP):
            time_event = self._next_event is not None and self._next_event <= end
            stop = self._next_event if time_event else end
            if stop - self.time > 4 * math.ulp(stop):
                reached, state_event = self._integrate(stop, time_event)
            else:                               # already there (an event within rounding of the end)
                reached, state_event = stop, False
            self.time = reached
            self._call("setTime", reached)
            step_event = False
            if self.needs_completed_step:
                step_event, terminate = self._call("completedIntegratorStep")
                if terminate:
                    raise Terminated(f"component '{self.name}' asked to end the simulation at t = {reached:.9g} s "
                                     f"(fmi{self.fmi}CompletedIntegratorStep)")
            if state_event:
                self.state_events += 1
            if state_event or step_event or (time_event and reached >= self._next_event):
                self._event_iteration(reached)
            if self._terminate is not None and reached < end:
                raise self._terminate
            if reached >= end:
                self.time = end
                return
        raise SimulationError(f"component '{self.name}': more than {MAX_EVENTS_PER_STEP} events between "
                              f"t = {t:.9g} s and {end:.9g} s (chattering); check the model or its inputs",
                              list(self.messages))

    def _integrate(self, stop, exactly):
        """CVODE from self.time towards stop (not past it when ``exactly``: a time event); restarted only
        where the right-hand side jumped, else it goes on with its history -> (time reached, root found)."""
        solver = self._solver
        if self._restart:
            solver.reset(self.time)
            self.restarts += 1
            self._restart = False
        if exactly:
            _set_stop_time(solver.cvode_mem, stop)
        self._error = None
        try:
            state_event, _, reached = solver.step(self.time, stop)
        except RuntimeError as exc:
            if self._error is not None:
                raise self.failure(self._error) from None
            raise SimulationError(f"component '{self.name}': CVODE failed between t = {self.time:.9g} s and "
                                  f"{stop:.9g} s: {solver.error_info[3] if solver.error_info else exc}; try a "
                                  f"tighter or looser \"tolerance\", or check the model", list(self.messages)) from None
        if self._error is not None:
            raise self.failure(self._error)
        return min(reached, stop), state_event


def _quiet(solver):
    """SUNDIALS 7 prints every error to stderr besides fmpy's handler: keep only fmpy's (the master
    reports the error itself)."""
    from fmpy.sundials.sundials_context import SUNContext_PushErrHandler, sundials_core

    sundials_core.SUNContext_ClearErrHandlers(solver.sunctx)
    SUNContext_PushErrHandler(solver.sunctx, solver.ehfun_, None)


def _set_stop_time(cvode_mem, stop):
    from fmpy.sundials.libraries import sundials_cvode

    function = sundials_cvode.CVodeSetStopTime
    function.argtypes, function.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
    function(cvode_mem, stop)


class _NoInput:
    """fmpy's solver applies input signals in its root function; the master sets inputs itself."""

    def apply(self, time, continuous=True, discrete=True, after_event=False):
        pass

