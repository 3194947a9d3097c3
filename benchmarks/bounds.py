"""Time and peak memory of the importers at their bounds: ``python benchmarks/bounds.py [--quick]``.

Each case is one ``--validate`` in a process of its own, measured by ``/usr/bin/time`` (wall time and
Maximum resident set size, the largest of the process and its children):

  arm      an n-joint planar arm (JSON) in a system of its plant alone, and in examples/planar3.json
           with every vector made n long (all four FMUs built for the arm); n = fmus.arms.MAX_JOINTS,
           and above it with the bound lifted (--joints), to find the largest arm within 1 GB
  ssp      an SSP folder of n conf_cs components in a chain, each link with a LinearTransformation
           (--components); its SSD must stay within cosim.description.bounded.MAX_XML_BYTES
  sweep    python -m cosim.sweep --validate of paper.json with one grid axis of n points (--points):
           the plan holds each axis's values, so one long axis is what costs memory

A fresh arm's FMUs are built on first use (build/arms/<hash>): the first figure of an arm includes
its build.  Nothing is asserted; the figures go to the closing note of issue 24.
"""
import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

LIFTED = "import sys, fmus.arms; fmus.arms.MAX_JOINTS = 10 ** 9; from cosim import master; sys.exit(master.main())"


def measured(command):
    """(exit code, wall s, peak RSS MB) of a command."""
    done = subprocess.run(["/usr/bin/time", "-f", "%e %M", *command], capture_output=True, text=True, cwd=ROOT)
    wall, kb = done.stderr.strip().splitlines()[-1].split()
    return done.returncode, float(wall), int(kb) / 1024


def planar_arm(folder, n, mass=1.0):
    joints = [{"name": f"j{i}", "a": 0.1, "alpha": 0.0, "d": 0.0, "mass": mass, "com": [-0.05, 0.0, 0.0],
               "inertia": {"xx": 1e-4, "yy": 1e-3, "zz": 1e-3}, "motor_inertia": 0.01} for i in range(n)]
    (folder / "arm.json").write_text(json.dumps({"name": f"arm{n}", "dh": "standard", "gravity": [0, -9.81, 0],
                                                 "joints": joints}))
    (folder / "plant.json").write_text(json.dumps({
        "components": {"plant": {"fmu": "builtin:plant", "build": {"arm": "arm.json"}}}, "connections": [],
        "experiment": {"start": 0.0, "stop": 1.0, "step": 0.1}}))

    def scale(v):
        if isinstance(v, dict):
            return {k: scale(x) for k, x in v.items()}
        if isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) and len(r) == 3 for r in v):
            return [[v[min(i, 2)][min(j, 2)] if i == j or max(i, j) < 3 else 0.0 for j in range(n)] for i in range(n)]
        if isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v):
            return [v[min(i, 2)] for i in range(n)]
        return v
    full = json.dumps(scale(json.loads((ROOT / "examples" / "planar3.json").read_text())))
    (folder / "full.json").write_text(full.replace('"arms/planar3.json"', '"arm.json"'))


def ssp_chain(folder, n):
    from conformance.build import fmu

    connectors = ('<ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
                  '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>')
    comps = "".join(f'<ssd:Component name="c{i}" source="resources/conf_cs.fmu">{connectors}</ssd:Component>'
                    for i in range(n))
    links = "".join(f'<ssd:Connection startElement="c{i}" startConnector="y" endElement="c{i + 1}" endConnector="u">'
                    f'<ssc:LinearTransformation factor="0.5"/></ssd:Connection>' for i in range(n - 1))
    (folder / "resources").mkdir(parents=True)
    shutil.copy(fmu("cs"), folder / "resources" / "conf_cs.fmu")
    (folder / "SystemStructure.ssd").write_text(
        '<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription version="1.0" name="chain" '
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
        f'<ssd:System name="top"><ssd:Elements>{comps}</ssd:Elements><ssd:Connections>{links}</ssd:Connections>'
        '</ssd:System><ssd:DefaultExperiment startTime="0.0" stopTime="1.0"><ssd:Annotations>'
        '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm><osp:FixedStepAlgorithm '
        'baseStepSize="0.1"/></osp:Algorithm></ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>'
        '</ssd:SystemStructureDescription>')
    return (folder / "SystemStructure.ssd").stat().st_size


def main(argv=None):
    from fmus import arms

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes only")
    p.add_argument("--joints", type=int, nargs="*", default=None, help="arms above the bound (default 200 275 300)")
    p.add_argument("--components", type=int, nargs="*", default=None, help="SSP sizes (default 10^4 10^5 165000)")
    p.add_argument("--points", type=int, nargs="*", default=None, help="sweep axis sizes (default 10^6 10^7)")
    args = p.parse_args(argv)
    joints = args.joints if args.joints is not None else ([] if args.quick else [200, 275, 300])
    components = args.components if args.components is not None else ([1000] if args.quick else
                                                                       [10_000, 100_000, 165_000])
    points = args.points if args.points is not None else ([10_000] if args.quick else [1_000_000, 10_000_000])
    python = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in [arms.MAX_JOINTS] + joints:
            folder = tmp / f"arm{n}"
            folder.mkdir()
            planar_arm(folder, n)
            for system in ("plant", "full") if n == arms.MAX_JOINTS else ("plant",):
                command = [python, "-c", LIFTED, str(folder / f"{system}.json"), "--validate", "-q"]
                for when in ("first", "cached"):
                    code, wall, mb = measured(command)
                    print(f"arm {n:6d} joints, {system:5s} ({when}):  exit {code}, {wall:7.1f} s, {mb:7.0f} MB")
        for n in components:
            size = ssp_chain(tmp / f"ssp{n}", n)
            code, wall, mb = measured([python, "-m", "cosim.master", str(tmp / f"ssp{n}"), "--validate", "-q"])
            print(f"ssp {n:7d} components ({size / 2 ** 20:.1f} MiB SSD):  exit {code}, {wall:7.1f} s, {mb:7.0f} MB")
        for n in points:
            path = tmp / f"sweep{n}.json"
            path.write_text(json.dumps({"name": "axis", "system": str(ROOT / "paper.json"),
                                        "parameters": {"plant.mu_c": {"grid": {"linspace": [0, 20, n]}}}}))
            code, wall, mb = measured([python, "-m", "cosim.sweep", str(path), "--validate", "-q", "-o",
                                       str(tmp / f"out{n}")])
            print(f"sweep axis of {n:9d} points:  exit {code}, {wall:7.1f} s, {mb:7.0f} MB")


if __name__ == "__main__":
    main()
