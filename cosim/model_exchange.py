"""Model-exchange FMUs as components: the master integrates them itself.

Many Modelica tools export FMI 2.0 model exchange only.  ``ModelExchangeComponent`` has the
interface of ``component.Component`` (the algorithms cannot tell the difference) and does one
communication step [t, t+h] like this:

  1. The inputs set for the step are piecewise constant, so t is an event: event mode, event
     iteration (fmi2NewDiscreteStates until no new discrete states are needed), continuous-time
     mode.  The plant of this project settles its friction modes here, as its co-simulation
     step does at the start of each sub-step.
  2. CVODE (SUNDIALS, through fmpy.sundials: BDF, Newton with a dense finite-difference
     Jacobian, relative tolerance ``tolerance``, absolute tolerance ``tolerance`` times the
     states' nominal values, internal steps at most h) is restarted at t and integrates
     towards t+h with root finding on the event indicators.
  3. At a root (a state event, e.g. a joint's velocity reversing or a stuck joint breaking
     away) the step stops there, does the event iteration, restarts CVODE and goes on; the
     same at a time event the FMU announced, and when fmi2CompletedIntegratorStep asks.
  4. At t+h the outputs are read like those of a co-simulation FMU.

CVODE is restarted at every communication point and event because the right-hand side jumps
there; its multistep history would be wrong across the jump.  Hence the FMU state saved by
``save_state`` is all there is to roll back (algebraic loops), and ``restore_state`` needs no
solver state.

Why CVODE: it ships with fmpy (no extra dependency), it is the integrator of fmpy's own
model-exchange simulation, it locates roots of the event indicators exactly, and a variable
step with a tolerance keeps the results of an exported model independent of the
communication step (a fixed-step RK4 would only reproduce our co-simulation plant's own
discretization error).
"""
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model

from .component import Component
from .errors import FmuError, SimulationError

DEFAULT_TOLERANCE = 1e-8
MAX_EVENTS_PER_STEP = 1000
#: FMI callbacks run inside CVODE; an exception there cannot cross the C boundary, so it is
#: kept and CVODE is told to stop (return -1).
_STOP = -1


def make_component(name, fmu_file, spec=None):
    """The component for one system member: model exchange when the FMU has no co-simulation
    interface or the description asks for it ("interface": "model-exchange")."""
    interface = getattr(spec, "interface", None)
    if interface == "co-simulation" and fmu_file.md.coSimulation is None:
        raise FmuError(f"component '{name}': the description asks for co-simulation, but {fmu_file.path} has "
                       f"no CoSimulation interface; remove \"interface\" to integrate it as model exchange")
    if interface == "model-exchange" or fmu_file.md.coSimulation is None:
        if fmu_file.md.modelExchange is None:
            raise FmuError(f"component '{name}': the description asks for model exchange, but {fmu_file.path} "
                           f"has no ModelExchange interface; remove \"interface\" to use co-simulation")
        return ModelExchangeComponent(name, fmu_file, tolerance=getattr(spec, "tolerance", None))
    return Component(name, fmu_file)


def can_save_state(fmu_file, spec=None):
    """Whether the interface this member runs through can save and restore its state."""
    use_me = getattr(spec, "interface", None) == "model-exchange" or fmu_file.md.coSimulation is None
    interface = fmu_file.md.modelExchange if use_me else fmu_file.md.coSimulation
    return bool(interface is not None and interface.canGetAndSetFMUstate)


class ModelExchangeComponent(Component):
    """An FMI 2.0 model-exchange FMU stepped like a co-simulation component."""

    interface = "modelExchange"
    fmpy_class = FMU2Model

    def __init__(self, name, fmu_file, tolerance=None, log_limit=200):
        super().__init__(name, fmu_file, log_limit)
        self.tolerance = tolerance or DEFAULT_TOLERANCE
        self.nx = self.md.numberOfContinuousStates
        self.nz = self.md.numberOfEventIndicators
        self.needs_completed_step = self.md.modelExchange.needsCompletedIntegratorStep
        self.events = 0           # event iterations so far (communication points included)
        self.state_events = 0     # of which roots of the event indicators
        self._solver = None
        self._max_step = None
        self._error = None
        self._next_event = None   # a time event announced by the FMU

    # --- event mode --------------------------------------------------------------------------
    def _event_iteration(self, t):
        """Event mode at t: iterate fmi2NewDiscreteStates, then back to continuous-time mode."""
        self._call("enterEventMode")
        self._discrete_states(t)
        self._call("enterContinuousTimeMode")

    def _discrete_states(self, t):
        for _ in range(MAX_EVENTS_PER_STEP):
            needed, terminate, _, _, defined, next_time = self._call("newDiscreteStates")
            if terminate:
                raise SimulationError(f"component '{self.name}': the FMU asked to terminate the simulation at "
                                      f"t = {t:.9g} s (fmi2NewDiscreteStates); the FMU's log:", list(self.messages))
            if not needed:
                self._next_event = next_time if defined else None
                self.events += 1
                return
        raise SimulationError(f"component '{self.name}': the event iteration at t = {t:.9g} s did not settle after "
                              f"{MAX_EVENTS_PER_STEP} rounds of fmi2NewDiscreteStates", list(self.messages))

    # --- life cycle ------------------------------------------------------------------------
    def exit_initialization(self, start):
        self._call("exitInitializationMode", error=FmuError)
        self._discrete_states(start)            # the initial event iteration, still in event mode
        self._call("enterContinuousTimeMode", error=FmuError)
        self.time = start
        self._solver = self._make_solver(start)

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
        return Solver(nx=self.nx, nz=self.nz, get_x=slave.getContinuousStates, set_x=slave.setContinuousStates,
                      get_dx=slave.getDerivatives, get_z=slave.getEventIndicators,
                      get_nominals=slave.getNominalsOfContinuousStates, set_time=slave.setTime, input=_NoInput(),
                      startTime=start, maxStep=float("inf"), relativeTolerance=self.tolerance,
                      maxNumSteps=100_000)

    def _guard(self, function, *args):
        try:
            return function(*args)
        except FMICallException as exc:
            self._error = exc
            return _STOP

    def do_step(self, t, h):
        self.time = t
        end = t + h
        self._call("setTime", t)
        self._event_iteration(t)                # the inputs jumped at t
        if h != self._max_step:
            from fmpy.sundials import CVodeSetMaxStep
            CVodeSetMaxStep(self._solver.cvode_mem, h)
            self._max_step = h
        for _ in range(MAX_EVENTS_PER_STEP):
            stop = end if self._next_event is None or self._next_event >= end else self._next_event
            self._solver.reset(self.time)   # restart from the FMU's states: the right-hand side jumped
            self._error = None
            try:
                state_event, _, reached = self._solver.step(self.time, stop)
            except RuntimeError as exc:
                if self._error is not None:
                    raise self.failure(self._error) from None
                raise SimulationError(f"component '{self.name}': CVODE failed between t = {self.time:.9g} s and "
                                      f"{stop:.9g} s: {exc}; try a tighter or looser \"tolerance\", or check the "
                                      f"model", list(self.messages)) from None
            if self._error is not None:
                raise self.failure(self._error)
            self.time = reached
            self._call("setTime", reached)
            step_event = False
            if self.needs_completed_step:
                step_event, terminate = self._call("completedIntegratorStep")
                if terminate:
                    raise SimulationError(f"component '{self.name}': the FMU asked to terminate at "
                                          f"t = {reached:.9g} s", list(self.messages))
            time_event = self._next_event is not None and reached >= self._next_event
            if state_event:
                self.state_events += 1
            if state_event or time_event or step_event:
                self._event_iteration(reached)
            if reached >= end:
                self.time = end
                return
        raise SimulationError(f"component '{self.name}': more than {MAX_EVENTS_PER_STEP} events between "
                              f"t = {t:.9g} s and {end:.9g} s (chattering); check the model or its inputs",
                              list(self.messages))


class _NoInput:
    """fmpy's solver applies input signals in its root function; the master sets inputs itself."""

    def apply(self, time, continuous=True, discrete=True, after_event=False):
        pass

