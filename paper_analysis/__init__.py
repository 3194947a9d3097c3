"""The analysis of the paper's study (Guo et al., Section 5): not part of the generic master.

  metrics         eq. (34) RMS error, maximum error, torque chattering, the observer's response
  step_response   the observer's response to each friction step, as textbooks define it
  figures         Figures 3-6 and the ensemble figure
  style           the figures' look and the one colour of each controller
  ensemble        ensembles over perturbed initial states (through cosim.sweep)
  sweep_figures   the figures of a parameter sweep
"""
