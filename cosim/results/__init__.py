"""Floor 4, the results: what a run hands its result observers, and where it goes.

  recorder    the result-observer interface and its call order; streaming CSV, in-memory recorder
  output      the output folder: checked before a run, locked while it runs, atomic writes
  live        the live scope: a page on 127.0.0.1 that plots the runs as they go (server-sent events)
  progress    the one progress line of the master and the sweep
  analysis    the analysis plug-in interface: an analysis found by name (entry point group
              cosim.analyses), its settings checked by its schema, and the order it is called in
"""
