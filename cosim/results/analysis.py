"""Analyses as plug-ins: the metrics, tables and figures a study wants from its runs, which the
master and the sweep know only by name.

A system description names its analysis: ``"analysis": {"plugin": NAME, ...its settings}``.  The
name is looked up among the analyses registered with ``register_analysis`` (tests, notebooks),
then the installed entry points of the group ``cosim.analyses`` (pyproject.toml).  An analysis is
an object with ``schema()`` and any of the methods below; the master and the sweep call only the
methods it has (``supports``), always with the checked settings (the ``analysis`` object as
written, ``plugin`` included) first.  Call order, in the spirit of libcosim's observer.hpp:

  schema()                                  when the description or sweep is loaded: the JSON
                                            Schema of the whole ``analysis`` object; every
                                            violation is a config error with its JSON path
  outputs                                   (attribute) names of the files it writes into the
                                            output folder, which no variant may take
  check(settings, runs)                     master, before any run; ``runs`` are the
                                            ``execution.Run`` of every variant (structures made,
                                            nothing run): returns warnings, raises ConfigError
  report(settings, finished, out, figures)  master, after the runs, when at least one CSV was
                                            written: ``finished`` lists ``Finished`` of every run
                                            (path None where none was written; ``frame()`` its
                                            values, as the CSV holds them); writes its files
                                            into ``out``, prints its table, draws its figures if
                                            ``figures``; returns (figure paths, notes: lines the
                                            master prints after its summary of the runs)
  ensemble(settings, study, request, out)   master --ensemble N, after report (``Ensemble``):
                                            runs, prints and writes the ensemble; returns figure
                                            paths (an analysis without it refuses --ensemble)
  live_signals(settings, run)               master --live without --live-signals, before any run
                                            (``run`` as for check): what the live scope
                                            (cosim.results.live) shows, {"plots": [{"title",
                                            "signals": [recorded columns]}], "drawing": None or
                                            {"source": the body of a JavaScript function (ctx,
                                            width, height, v) that draws on a canvas from v, the
                                            latest value of each signal, "signals": [columns]}}
  columns(settings, runs)                   sweep, while planning (``runs`` as for check): the
                                            metric columns of a run's row in runs.csv
  values(settings, frame)                   sweep, at the end of every successful run, on its
                                            worker: {column: value}; ``frame`` maps "time" and
                                            each recorded column to a float array
  summary_columns(settings, columns)        sweep, after its runs: {column: header} of the
                                            columns whose min/median/max the summary prints
  sweep_figures(settings, plan, frame, out) sweep, after its runs and for --figures-only:
                                            ``frame`` the plan's rows of runs.csv (pandas);
                                            returns figure paths

A system without ``analysis`` gets the master's generic summary and sweep rows without metrics.
"""
from dataclasses import dataclass
from ..description import config
from ..errors import ConfigError, CosimError, did_you_mean
from ..fmi import entry_points
from .recorder import read_csv

ENTRY_POINT_GROUP = "cosim.analyses"
_REGISTERED = {}     # name -> analysis, registered at run time, found before the entry points


@dataclass
class Selected:
    """The analysis a description names, with its checked settings."""
    name: str
    plugin: object
    settings: dict

    def supports(self, method):
        return callable(getattr(self.plugin, method, None))

    @property
    def outputs(self):
        return tuple(getattr(self.plugin, "outputs", ()))


@dataclass
class Finished:
    """One run as ``report`` sees it: its variant, its CSV (None when none was written), how it ended, and
    the values of its CSV as its recorder kept them (``series``, cosim.results.recorder.CsvRecorder.series;
    None: ``frame()`` reads them from the file)."""
    variant: str
    path: object
    status: str
    steps: int
    series: dict = None

    def frame(self):
        """{column: float array} of the run's CSV, every value exactly as written."""
        return self.series if self.series is not None else read_csv(self.path)


@dataclass
class Ensemble:
    """What --ensemble asks for: N runs per variant, the variants, the experiment overrides, an
    executor factory (plan -> executor, cosim.sweep), whether to show progress and draw figures."""
    samples: int
    variants: list
    overrides: dict
    executor: object
    progress: bool
    figures: bool


def register_analysis(name, analysis):
    """Offer ``analysis`` under ``name`` to every description loaded later (before the entry points)."""
    _REGISTERED[name] = analysis


def unregister_analysis(name):
    _REGISTERED.pop(name, None)


def names():
    """The names of every analysis: the registered ones, then the installed entry points."""
    return list(dict.fromkeys([*_REGISTERED, *(e.name for e in entry_points.group(ENTRY_POINT_GROUP))]))


def find(name, where="$.analysis.plugin"):
    """The analysis of that name; ConfigError (exit 2) naming the installed ones when there is none."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    for entry in entry_points.group(ENTRY_POINT_GROUP):
        if entry.name == name:
            try:
                return entry.load()
            except Exception as exc:  # noqa: BLE001 - a broken installation, said as such
                raise CosimError(f"the analysis '{name}' ({entry.value}) cannot be loaded: {type(exc).__name__}: "
                                 f"{exc}; reinstall the package that provides it") from None
    known = names()
    raise ConfigError(f"{where}: no analysis '{name}'{did_you_mean(name, known)}; installed analyses: "
                      + (", ".join(known) if known else f"none (none is registered in the entry point group "
                                                          f"{ENTRY_POINT_GROUP})"))


def select(settings, source):
    """The analysis named by ``settings`` (a description's ``analysis`` object), checked against its
    schema; None when there is none.  ``source`` names the file(s) for the messages."""
    if not settings:
        return None
    if not isinstance(settings.get("plugin"), str):
        raise ConfigError(f"{source}: $.analysis: an analysis names its plug-in, e.g. \"plugin\": \"NAME\"; "
                          f"installed analyses: {', '.join(names()) or 'none'}")
    plugin = find(settings["plugin"])
    problems = config.schema_problems(settings, plugin.schema(), prefix=("analysis",))
    if problems:
        raise ConfigError(f"{source}: {len(problems)} problem(s) in the settings of the analysis "
                          f"'{settings['plugin']}'", problems)
    return Selected(settings["plugin"], plugin, dict(settings))
