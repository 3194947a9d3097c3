"""The analysis of the paper's study (Guo et al., Section 5): not part of the generic master, which
reaches it by name only, as the analysis plug-in ``ndo-ntsmc`` (cosim.results.analysis).

  plugin          ANALYSIS, the plug-in object: what the master and the sweep call, in their order
  settings.schema.json  its settings (the description's ``analysis``), Table 2's values included
  table2          metrics.csv and observer_steps.csv, printed next to the paper's Table 2
  metrics         eq. (34) RMS error, maximum error, torque chattering, the observer's response
  step_response   the observer's response to each friction step, as textbooks define it
  figures         Figures 3-6 and the ensemble figure
  style           the figures' look and the one colour of each controller
  ensemble        ensembles over perturbed initial states (through cosim.sweep)
  sweep_figures   the figures of a parameter sweep
  live            what the live scope shows: q and q_d per joint, tau, f_hat against tau_f, the arm's stick drawing
"""
