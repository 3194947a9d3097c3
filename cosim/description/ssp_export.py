"""Export one variant of a system description as an SSP 1.0 archive for other FMI masters.

    python -m cosim.description.ssp_export system.json -v VARIANT -o build/system.ssp

The .ssp (a zip) holds SystemStructure.ssd and the FMUs under resources/.  The SSD lists every
component with its input and output connectors (type and unit) and its interface
(``implementation``), binds the parameters of the description inline in one parameter set named
after the system (Ecos applies a set by name), and writes each connection element by element
(vector shorthand and name aliases resolved), with an ssc:LinearTransformation where the
description declares a unit conversion.  DefaultExperiment carries start and stop, the fixed
step as the Open Simulation Platform annotation that libcosim reads, and what SSP 1.0 has no
element for (algorithm, loop settings, order, recorded variables; a component's tolerance and
logging) as annotations of this master, which cosim.description.ssp_import reads back.  The written SSD is checked
against the SSP 1.0 schema that fmpy ships before the archive is written.

Its exit codes are those of cosim.errors.EXIT_CODES but the run's and the cluster's (--help lists them).
"""
import argparse
import zipfile
from pathlib import Path
from xml.etree.ElementTree import (
    Element,
    SubElement,
    indent,
    register_namespace,
    tostring,
)

from ..cli import add_common_options, run_and_leave, run_command
from ..errors import ConfigError, OutputError, code_of, epilog
from ..fmi.loader import load_fmus
from ..fmi.value_types import TYPES
from ..results.output import atomic_write
from ..run.system import SystemStructure
from . import config

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
COSIM = "urn:cosim:ssp-annotations"           # this master's settings that SSP 1.0 has no element for
for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP), ("cosim", COSIM)):
    register_namespace(prefix, uri)
FMU_TYPE = "application/x-fmu-sharedlibrary"
KINDS = {"input": "input", "output": "output"}
IMPLEMENTATIONS = {"co-simulation": "CoSimulation", "model-exchange": "ModelExchange"}


def qualified(ns, tag):
    """An ElementTree tag in a namespace: {ns}tag."""
    return f"{{{ns}}}{tag}"


_q = qualified


def system_structure(system, files, structure, sources):
    """The SystemStructure.ssd element; ``sources`` maps component -> path inside the archive."""
    root = Element(_q(SSD, "SystemStructureDescription"), version="1.0", name=system.name[:200],
                   generationTool="cosim.ssp")
    parameter_set = _system_name(system)      # one set for the whole system: a master applies it by name
    ssd_system = SubElement(root, _q(SSD, "System"), name=parameter_set)
    elements = SubElement(ssd_system, _q(SSD, "Elements"))
    units = {}
    for name, comp in system.components.items():
        md = structure.files[name].md
        element = SubElement(elements, _q(SSD, "Component"), name=name, type=FMU_TYPE, source=sources[name],
                             **({"implementation": IMPLEMENTATIONS[comp.interface]} if comp.interface else {}))
        connectors = SubElement(element, _q(SSD, "Connectors"))
        for v in structure.files[name].variables.values():    # FMI 3.0 arrays by element: q[1], q[2]
            if v.causality not in KINDS:
                continue
            connector = SubElement(connectors, _q(SSD, "Connector"), name=v.name, kind=KINDS[v.causality])
            attrs = {}
            if TYPES[v.type].ssp == "Real" and v.unit:
                attrs["unit"] = v.unit
                units[v.unit] = _unit(md, v.unit)
            SubElement(connector, _q(SSC, TYPES[v.type].ssp), attrs)
        start_values = structure.start_values[name]
        if start_values:
            bindings = SubElement(element, _q(SSD, "ParameterBindings"))
            values = SubElement(SubElement(bindings, _q(SSD, "ParameterBinding")), _q(SSD, "ParameterValues"))
            pset = SubElement(values, _q(SSV, "ParameterSet"), version="1.0", name=parameter_set)
            params = SubElement(pset, _q(SSV, "Parameters"))
            for var, value in start_values.items():
                vtype = TYPES[structure.files[name].variables[var].type]
                p = SubElement(params, _q(SSV, "Parameter"), name=var)
                SubElement(p, _q(SSV, vtype.ssp), value=vtype.text(value))
        settings = {k: repr(v) for k, v in (("tolerance", comp.tolerance), ("logging", comp.logging)) if v is not None}
        if settings:
            SubElement(SubElement(SubElement(element, _q(SSD, "Annotations")), _q(SSC, "Annotation"), type=COSIM),
                       _q(COSIM, "Component"), settings)
    connections = SubElement(ssd_system, _q(SSD, "Connections"))
    for link in structure.links:
        c = SubElement(connections, _q(SSD, "Connection"), startElement=link.source[0],
                       startConnector=link.source[1], endElement=link.target[0], endConnector=link.target[1])
        if link.factor != 1.0 or link.offset != 0.0:
            SubElement(c, _q(SSC, "LinearTransformation"), factor=repr(link.factor), offset=repr(link.offset))
    if units:
        unit_list = SubElement(root, _q(SSD, "Units"))
        for unit, base in sorted(units.items()):
            SubElement(SubElement(unit_list, _q(SSC, "Unit"), name=unit), _q(SSC, "BaseUnit"), base)
    exp = system.experiment
    default = SubElement(root, _q(SSD, "DefaultExperiment"), startTime=repr(exp.start), stopTime=repr(exp.stop))
    annotation = SubElement(SubElement(default, _q(SSD, "Annotations")), _q(SSC, "Annotation"),
                            type="com.opensimulationplatform")
    algorithm = SubElement(annotation, _q(OSP, "Algorithm"))
    SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), baseStepSize=repr(exp.step))
    ours = {"algorithm": exp.algorithm, "loop_tolerance": repr(exp.loop_tolerance),
            "loop_max_iterations": str(exp.loop_max_iterations), "decimation": str(system.decimation),
            **({"order": " ".join(exp.order)} if exp.order else {}),
            **({"record": " ".join(system.record)} if system.record else {})}
    SubElement(SubElement(default[0], _q(SSC, "Annotation"), type=COSIM), _q(COSIM, "Experiment"), ours)
    indent(root, "  ")
    return root


def _system_name(system):
    return "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in system.variant) or "system"


def _unit(md, name):
    """BaseUnit attributes of a unit from the FMU's UnitDefinitions (empty when undefined)."""
    for unit in md.unitDefinitions:
        if unit.name == name and unit.baseUnit is not None:
            b = unit.baseUnit
            attrs = {k: str(getattr(b, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                     if getattr(b, k, 0)}
            if getattr(b, "factor", 1.0) != 1.0:
                attrs["factor"] = repr(b.factor)
            if getattr(b, "offset", 0.0) != 0.0:
                attrs["offset"] = repr(b.offset)
            return attrs
    return {}


#: Deflate level of the archive: 1, fastest.  The FMUs it holds are zip files themselves (their Python runtime
#: stored uncompressed): level 1 writes 10 % more bytes than the default 6 in a third of the time (1.2 s less
#: CPU for the paper's four FMUs).
FAST = 1


def export(config_path, variant=None, output=None, overrides=None):
    """Write the .ssp of one variant; return its path."""
    study = config.load(config_path)
    system = study.system(variant, overrides)
    for name in (n for n, spec in system.components.items() if spec.table is not None):
        raise ConfigError(f"$.components.{name}: an input table has no SSP 1.0 form; export a variant without it")
    files = load_fmus(system)
    structure = SystemStructure(system, files)
    output = Path(output) if output else study.path.parent / "build" / f"{study.path.stem}-{system.variant}.ssp"
    sources, archive = {}, {}
    for name in system.components:
        path = Path(files[name].path).resolve()
        entry = archive.setdefault(path, f"resources/{_unique(path.name, archive.values())}")
        sources[name] = entry
    root = system_structure(system, files, structure, sources)
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8", xml_declaration=False)
    _check_schema(xml)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(output, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED,
                                                             compresslevel=FAST) as zf:
            zf.writestr("SystemStructure.ssd", xml)
            for path, entry in archive.items():
                zf.write(path, entry)
    except OSError as exc:
        raise OutputError(f"cannot write {output}: {exc.strerror}; choose another path with -o") from None
    return output


def _unique(name, taken):
    taken = {Path(t).name for t in taken}
    stem, suffix, k = Path(name).stem, Path(name).suffix, 1
    while name in taken:
        k += 1
        name = f"{stem}_{k}{suffix}"
    return name


def _check_schema(xml):
    """Validate against the SSP 1.0 XSD shipped with fmpy (a bug of ours if it fails)."""
    from fmpy.ssp.ssd import validate_tree
    from lxml import etree

    validate_tree(etree.fromstring(xml), "SystemStructureDescription.xsd")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m cosim.description.ssp_export", description=__doc__.splitlines()[0],
                                epilog=epilog(leave_out=[code_of(n) for n in ("simulation error", "cluster error")]),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="JSON system description")
    p.add_argument("-v", "--variant", help="variant to export (default: the first)")
    p.add_argument("-o", "--output", help="the .ssp to write (default: build/<config>-<variant>.ssp next to it)")
    p.add_argument("--stop", type=float, help="override the stop time [s]")
    p.add_argument("--step", type=float, help="override the communication step [s]")
    args = add_common_options(p, progress=False).parse_args(argv)
    return run_command(_export, args, where="during the export", outcome="nothing was written")


def _export(args):
    overrides = {k: v for k, v in (("stop", args.stop), ("step", args.step)) if v is not None}
    print(export(args.config, args.variant, args.output, overrides))
    return 0


def cli():
    """The command: ``main()``, then leave without finalizing the interpreter (see cosim.cli.leave_process)."""
    run_and_leave(main)


if __name__ == "__main__":
    cli()
