"""Write a system description around the test FMUs, run it with the master, keep the samples in memory."""
import json

import numpy as np

from cosim.description import config
from cosim.results.recorder import Observer
from cosim.run import execution

from .build_test_fmus import fmu


class Memory(Observer):
    """Every recorded row, in memory; ``frame[name]`` is one column as a float array."""

    def start(self, columns, n_samples):
        self.columns = ["time"] + list(columns)
        self.rows = []
        self.status = None

    def sample(self, k, row):
        self.rows.append(list(row))

    def end(self, status):
        self.status = status

    def __getitem__(self, name):
        return np.array([row[self.columns.index(name)] for row in self.rows])


def description(components, connections=(), experiment=None, record=()):
    """A system description: ``components`` maps instance name -> (test FMU name, parameters)."""
    data = {"components": {name: {"fmu": str(fmu(kind)), "parameters": dict(params)}
                           for name, (kind, params) in components.items()},
            "connections": [dict(c) for c in connections],
            "experiment": dict(experiment or {"start": 0.0, "stop": 1.0, "step": 0.1})}
    if record:
        data["outputs"] = {"variables": list(record)}
    return data


def system(tmp_path, data, name="system"):
    """Load ``data`` as a system description file, as the command line does; return its system."""
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")
    return config.load(path).system()


def run(tmp_path, data, observers=(), name="system"):
    """Prepare and execute one run; return (RunResult, Memory with the samples, Run)."""
    prepared = execution.Run(system(tmp_path, data, name))
    memory = Memory()
    result = prepared.execute([memory, *observers])
    return result, memory, prepared
