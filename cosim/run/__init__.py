"""Floor 3, the run: a description and its FMUs made into a system and stepped on the time grid.

  system      the system structure: connections checked against the FMUs, start values, order, loops
  algorithms  the registry of master algorithms (Gauss-Seidel, Jacobi): how they exchange and step
  loops       algebraic loops: Gauss-Seidel passes with Aitken acceleration and state rollback
  table_source  an input table as a component: fmpy's interpolation, held discrete values, events
  step_loop   the step loop compiled from step_loop.c, bit for bit the Python loop of execution,
              which runs where it cannot
  compiler    the system C compiler that builds step_loop.c (and the tests' C FMUs)
  kernel_cache  the cache of compiled kernels: built once per source, its hash checked before use
  pacing      paced runs: absolute deadlines against the wall clock (real time), the lateness of each point
  execution   one run: initialization, the exact time grid t_k = t_0 + k h, signals, result observers
  watchdog    ends a run stuck in an FMU call (step and run timeouts, a second signal, exit() in an FMU)
"""
