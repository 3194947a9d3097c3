"""Benchmarks of the master and the FMUs: ``python -m benchmarks [--quick]``, from the repository root.

Not part of the installed product (pyproject installs cosim, fmus and studies only).  Prints, from
one run so that the figures are comparable (docs/performance.md explains each):
  paper study       wall time of each controller run and of the whole study, with CSV recording;
                    the same equations in one Python loop without FMI (inprocess_paper.py),
                    whose results must be identical, and the ratio co-simulation / in-process
  per-step split    where a step of NDO-NTSMC goes: each FMU's doStep, setReal and getReal, the
                    master's copying of values, recording, and the rest of the master
  call floor        the same FMI calls made by a bare loop over fmpy, with no master around them,
                    for the paper FMUs and for chains of no-op FMUs (C and pythonfmu): the master's
                    overhead per FMU per step is ours minus that floor
  C host            our FMUs in a host that is not Python (tests/fmu_host.c) against fmpy, per FMU
                    and step, from its main thread and a worker thread, and with pythonfmu's own
                    binary (before fmus/pyloader)
  scaling           chains of 1..30 small FMUs, runs of 1e3..1e5 steps: cost per FMU and per step
  memory            resident memory along a long recorded run (results stream to disk)
  libcosim          the same FMUs and step in libcosim (libcosimpy, from our SSP export), against
                    our Jacobi master, each in a fresh process on the same core
  arms              FMUs built for an arm: the PUMA plant alone on recorded torques with each crossing
                    search and model code, one evaluation of M and C dq + G generic and specialized,
                    plant, observer and controller step cost for n = 2, 3, 6, and the time of the
                    6-DOF study (examples/puma560.json)
  whole process     python -m cosim.master against libcosim's process, start-up included (process.py),
                    with libcosim writing nothing and writing its results
  start-up          fresh processes: our start-up against libcosim's, a one-FMU run against fmpy simulate;
                    the import time of each part (python -X importtime); extraction, schema check and
                    entry points with and without their caches
  targets           the figures above next to the targets of issues 3, 6, 13, 14, 16, 22 and 26
``python -m benchmarks --record FILE`` also saves the figures as data (record.py: what
``python -m studies.report --only benchmarks`` writes into docs/data/benchmarks.json and renders into
docs/performance.md, README.md and docs/interop.md).
``python -m benchmarks.before_after OTHER`` runs a study's variants in another checkout and in this
one, interleaved, each in a fresh pinned process (before/after figures of a change).
One module per section; timing.py has the machine description, the timing helpers and the
workloads, bench_fmus/ the benchmark's own FMUs.  Every timing is the best of --repeat runs,
measurement and reference interleaved; the process pins itself to one core (--cpu, default 0) so
that all figures share the same conditions.  Nothing about time is asserted: the figures are
printed.
"""
