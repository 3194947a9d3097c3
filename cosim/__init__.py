"""Co-simulation master for FMI 2.0 and 3.0 co-simulation and model-exchange FMUs, built on fmpy.

A run flows config -> loader -> system -> algorithm -> execution -> recorder; modules, one
concern each:
  config          read and check a JSON system description (all problems at once, with JSON paths)
  loader          where the FMUs come from (paths, builtin:NAME providers) and the checks of an FMU file
  component       one FMU instance: every FMI call through one wrapper that names the component
  model_exchange  model-exchange FMUs, integrated by the master (CVODE with events)
  fmi3_model      FMI 3.0 descriptions: arrays as named elements, structural dimensions, clocks refused
  fmi3_component  FMI 3.0 instances (co-simulation, model exchange) with whole-array exchange
  interfaces      which component class runs a system member (FMI version, interface)
  signals         the value types of signals (Real, Integer, Boolean, String; FMI 3.0's Float32,
                  Int8..UInt64, Binary): one table all parts read, with a binding per FMI version
  system          the system structure: connections checked against model descriptions, start values,
                  dependency order, algebraic loops
  algorithm       the registry of master algorithms (Gauss-Seidel, Jacobi) and how they exchange and step
  loops           algebraic loops: Gauss-Seidel passes with Aitken acceleration
  execution       one run: initialization, the time grid, observers, failure handling
  recorder        observers that stream results to CSV and show progress
  output          the output folder check and atomic writes
  progress        the one progress line of the master and the sweep
  metrics         tracking metrics of the paper (eq. 34) and the observer response: the one list of them
  figures         the paper's Figures 3-6
  errors          the errors users see, with their exit codes
  cli             what every command shares: exit codes, signals, --debug
  master          python -m cosim.master paper.json
  ssp             SSP 1.0 export of a system description (python -m cosim.ssp)
  ssp_import      SSP 1.0 import: a .ssp or a folder read as a system description
  sweep           parameter sweeps and Monte Carlo studies on dask (python -m cosim.sweep), a package
The master knows nothing of this project's FMUs: they reach it as builtin:NAME through the entry
point group cosim.builtin_fmus (cosim.loader).
"""
