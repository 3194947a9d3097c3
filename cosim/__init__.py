"""Co-simulation master for FMI 2.0 co-simulation FMUs, built on fmpy.

Modules, one concern each:
  config     read and check a JSON system description (all problems at once, with JSON paths)
  component  one FMU instance: every FMI call through one wrapper that names the component
  system     the system structure: connections checked against model descriptions, dependency order
  algorithm  how values are exchanged and FMUs stepped (Gauss-Seidel, Jacobi, algebraic loops)
  execution  one run: initialization, the time grid, observers, failure handling
  recorder   observers that stream results to CSV and show progress
  metrics    tracking metrics of the paper (eq. 34) and the observer response
  figures    the paper's Figures 3-6
  master     the command line: python -m cosim.master paper.json
  model_exchange  model-exchange FMUs, integrated by the master (CVODE with events)
  ssp        SSP 1.0 export of a system description (python -m cosim.ssp)
  sweep      parameter sweeps and Monte Carlo studies on dask (python -m cosim.sweep)
  bench      benchmarks (python -m cosim.bench)
"""
