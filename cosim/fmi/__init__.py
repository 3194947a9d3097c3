"""Floor 1, the FMUs: where they come from, what they declare, one instance and every FMI call.

  loader            FMU files: paths and builtin:NAME providers (entry point group cosim.builtin_fmus), checks
  entry_points      the installed plug-ins (entry point groups), read in one scan per process
  digest            SHA-256 of the caches' keys (CPython's own for small data: no OpenSSL to load)
  fmu_cache         extracted FMUs kept between runs in the user cache, keyed by content, checked before each use
  binaries          the FMU's binary for this platform: the ELF check before it is loaded, advice when missing
  model_checks      which flaws of a model description refuse an FMU and which are warnings (strict or not)
  value_types       the value types of signals (FMI 2.0 and 3.0): one table, a binding per FMI version
  fmi2_cs           an FMI 2.0 co-simulation instance (FMI2CoSimulation): every FMI call through one wrapper
  fmi2_me           an FMI 2.0 model-exchange instance (FMI2ModelExchange), integrated with CVODE
  fmi3_description  FMI 3.0 model descriptions: arrays as named elements, structural dimensions
  fmi3              FMI 3.0 instances (FMI3CoSimulation, FMI3ModelExchange): whole arrays per call
  factory           which of those classes runs a component (FMI version, interface, isolation)
  scratch           temporary folders of a process, removed by a later one if it is killed
  blackbox          where a run is and its unwritten rows, in memory shared with cosim.supervisor
  isolation/        an FMU in a process of its own: proxy, host, the pipe protocol and the shared block of values
"""
