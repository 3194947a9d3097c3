"""C test FMUs that do what exported FMUs do (conf_cs.c: co-simulation, conf_me.c: model exchange)."""
