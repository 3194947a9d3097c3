"""Read an SSP 1.0 system (a .ssp archive, or a folder with SystemStructure.ssd and resources/) as a
system description, so that checking, --validate, -v, --stop and --step work as on JSON.

Each .ssd at the top of the archive is one variant, named by its ssd:System (SystemStructure.ssd first).
Honoured: FMU components (``implementation`` picks the interface), their connectors, connections with
ssc:LinearTransformation, or else the conversion between the connectors' units by the SSD's ssc:Units;
parameter bindings of components and systems with inline ssv:ParameterSets or .ssv files, a ``prefix``
and ssm:ParameterMappings (inline or .ssm; linear transformations; values with a unit converted to the
connector's); DefaultExperiment with the step from the OSP annotation or this master's (ssp_export);
nested systems, flattened: component c of system s becomes s_c, connections through the systems'
connectors joined end to end (ssp_paths).  Whatever else changes the numbers (mapping transformations,
signal dictionaries, non-FMU components, Binary or Enumeration values, sourceBase="component"), a number
that is not one, and a file outside the SSP (an absolute path, ../) are one error naming the element.
The XML is read within bounds (bounded: DOCTYPE and entities refused), the archive extracted as FMUs are.
"""
import atexit
import math
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree

from ..errors import ConfigError, FmuError, did_you_mean
from ..fmi.loader import safe_extract
from ..fmi.value_types import TYPES
from . import bounded, config, ssp_paths
from .ssp_export import COSIM, IMPLEMENTATIONS, OSP, SSC, SSD, SSV
from .ssp_export import qualified as _q
from .ssp_paths import label as _label

SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
DEFAULT_SSD = "SystemStructure.ssd"
INTERFACES = {v: k for k, v in IMPLEMENTATIONS.items()}
_VALUES = {"Real", "Integer", "Boolean", "String"}
MAX_NESTING = 100     # systems within systems


def is_ssp(path):
    path = Path(path)
    return path.suffix.lower() == ".ssp" or (path.is_dir() and (path / DEFAULT_SSD).is_file())


def load(path):
    """The study of an SSP: one variant per SSD; ConfigError (exit 2) naming the element otherwise."""
    path = Path(path).resolve()
    if path.is_dir():
        root = path
    elif path.is_file():
        try:
            root = safe_extract(path, DEFAULT_SSD, "an SSP")
        except FmuError as exc:
            raise ConfigError(str(exc)) from None
        atexit.register(shutil.rmtree, root, True)
    else:
        raise ConfigError(f"cannot read the system description {path}: No such file or directory")
    ssds = [root / DEFAULT_SSD] + sorted(p for p in root.glob("*.ssd") if p.name != DEFAULT_SSD)
    variants = {}
    for ssd in ssds:
        name, data = _Reader(root, ssd, path).description()
        problem = (f"a second system named '{name}'; variants need unique names" if name in variants else
                   bounded.file_name_problem(name, "the name of the system, which names its results,"))
        if problem:
            raise ConfigError(f"{path}: {ssd.name}: {problem}")
        variants[name] = data
    return SspStudy(path, variants)


class SspStudy(config.Study):
    """A study whose variants are the SSDs of one SSP (config.Study's interface)."""

    def __init__(self, path, variants):
        super().__init__(path, next(iter(variants.values())))
        self.variants = variants

    @property
    def variant_names(self):
        return list(self.variants)

    def system(self, variant=None, overrides=None):
        name = variant or self.variant_names[0]
        if name not in self.variants:
            raise ConfigError(f"{self.path}: no variant '{name}'{did_you_mean(name, self.variants)}; "
                              f"the systems of its SSDs are {', '.join(self.variants)}")
        data = self.variants[name]
        missing = [k for k in ("stop", "step") if k not in data["experiment"] and k not in (overrides or {})]
        if missing:
            raise ConfigError(f"{self.path}: the SSP gives no {' and no '.join(missing)} (ssd:DefaultExperiment "
                              f"stopTime; osp:FixedStepAlgorithm baseStepSize); give "
                              f"{' and '.join('--' + k for k in missing)}")
        experiment = {**data["experiment"], **(overrides or {})}
        problems = config.experiment_problems(experiment, "ssd:DefaultExperiment (with command-line overrides)")
        if problems:
            raise ConfigError(f"{self.path}: {problems[0]}")
        system = config.Study(self.path, {**data, "experiment": experiment}).system(None, None)
        system.variant = name
        for connection, where in zip(system.connections, data["_where"]):
            connection.where = where
        return system


class _Reader:
    """One SSD -> a system description (the dict config.load checks), or ConfigError naming the element."""

    def __init__(self, root, ssd, origin):
        self.root, self.ssd, self.origin = root, ssd, origin
        self.tree = _parse(ssd, f"{origin}: {ssd.name}")
        self.units = {u.get("name"): u.find(_q(SSC, "BaseUnit")) for u in self.tree.iter(_q(SSC, "Unit"))}
        self.components, self.parameters, self.system_values = {}, {}, []
        self.kinds = {}       # (system path, element or None, connector) -> (kind, type, unit)

    def fail(self, element, problem):
        name = element.get("name") if element is not None else None
        what = f"<{_local(element.tag)}{' ' + repr(name) if name else ''}>" if element is not None else ""
        raise ConfigError(f"{self.origin}: {self.ssd.name}: {what} {problem}".replace("  ", " "))

    def number(self, element, attribute, default=None, kind=float):
        """The finite number (float or int) an attribute gives, ``default`` when absent; exit 2 naming it otherwise."""
        if (text := element.get(attribute)) is None:
            return default
        try:
            value = kind(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            self.fail(element, f"has {attribute}={text!r}, which is not a finite "
                               f"{'integer' if kind is int else 'number'}; write a decimal number")
        return value

    def description(self):
        system = self.tree.find(_q(SSD, "System"))
        if self.tree.tag != _q(SSD, "SystemStructureDescription") or system is None:
            self.fail(self.tree, "is not an SSP 1.0 SystemStructureDescription with a System")
        connections = []
        self._system(system, (), connections)
        data = {"name": self.tree.get("name") or system.get("name"), "components": self.components,
                "connections": [], "experiment": self._experiment(), "_where": []}
        for source, target, factor, offset, where in list(self._flatten(connections)):
            data["connections"].append({"from": source, "to": target,
                                        **({"factor": factor} if factor != 1.0 else {}),
                                        **({"offset": offset} if offset != 0.0 else {})})
            data["_where"].append(where)
        for (comp, connector), value in self.parameters.items():
            self.components[comp].setdefault("parameters", {})[connector] = value
        ours = self._settings(self.tree.find(_q(SSD, "DefaultExperiment")), "Experiment")
        outputs = ["_".join(s + (c,)) + f".{n}" for (s, c, n), (kind, _, _) in self.kinds.items()
                   if kind == "output" and c]
        data["outputs"] = {"variables": ours.get("record").split() if ours.get("record") is not None else
                           [o for o in outputs if o.split(".", 1)[0] in self.components]}
        if ours.get("decimation"):
            data["outputs"]["decimation"] = self.number(ours, "decimation", kind=int)
        checked = {k: v for k, v in data.items() if k != "_where"}   # stop and step may come from the command line:
        checked["experiment"] = {"stop": 1.0, "step": 1.0, **data["experiment"]}   # SspStudy.system checks them
        problems = config.schema_problems(checked, config.system_schema())
        if problems:
            raise ConfigError(f"{self.origin}: {self.ssd.name}: {len(problems)} problem(s) in the system it "
                              f"describes", problems)
        return system.get("name") or self.ssd.stem, data

    # --- systems and their elements -------------------------------------------------------------
    def _system(self, system, path, connections):
        if len(path) > MAX_NESTING:
            self.fail(system, f"is nested {len(path)} systems deep, more than {MAX_NESTING}; flatten the systems")
        self._connectors(system, path, None)
        for element in _children(system, "Elements"):
            tag = _local(element.tag)
            if tag == "System":
                self._system(element, path + (element.get("name"),), connections)
            elif tag == "Component":
                self._component(element, path)
            else:
                self.fail(element, "is not supported (only FMU components and nested systems are)")
        for child in system:
            if _local(child.tag) == "SignalDictionaries":
                self.fail(child, "are not supported; connect the components directly")
        connections += [(path, c) for c in _children(system, "Connections")]
        self._bindings(system, path, None)

    def _component(self, element, path):
        name = "_".join(path + (element.get("name"),))
        if element.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
            self.fail(element, f"has type '{element.get('type')}'; only FMUs (application/x-fmu-sharedlibrary) "
                               f"are supported")
        if name in self.components:
            self.fail(element, f"flattens to the name '{name}' of another component; rename one of them")
        spec = {"fmu": str(self._resource(element, element.get("source")))}
        implementation = element.get("implementation", "any")
        if implementation != "any":
            if implementation not in INTERFACES:
                self.fail(element, f"has implementation '{implementation}'; use CoSimulation, ModelExchange or any")
            spec["interface"] = INTERFACES[implementation]
        settings = self._settings(element, "Component")
        if settings.get("tolerance") is not None:
            spec["tolerance"] = self.number(settings, "tolerance")
        if settings.get("logging") is not None:
            spec["logging"] = settings["logging"] == "True"
        self.components[name] = spec
        self._connectors(element, path, element.get("name"))
        self._bindings(element, path, element.get("name"))

    def _connectors(self, element, path, name):
        for connector in _children(element, "Connectors"):
            typed = [c for c in connector if _local(c.tag) in _VALUES | {"Enumeration", "Binary"}]
            vtype = _local(typed[0].tag) if typed else None
            unit = typed[0].get("unit") if typed else None
            self.kinds[path, name, connector.get("name")] = (connector.get("kind"), vtype, unit)

    # --- connections: joined end to end through the systems' connectors -----------------------
    def _flatten(self, connections):
        for path, c in connections:
            for t in c:
                if _local(t.tag) in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                                     "EnumerationMappingTransformation"):
                    self.fail(c, f"with {_local(t.tag)} is not supported; map the values in an FMU")
        paths = ssp_paths.Paths(connections, self._transformation, lambda p: "_".join(p) in self.components, self.fail)
        self._system_values(paths)
        for start in [s for s in paths.edges if paths.is_component(s[0])]:
            for end, ((factor, offset), c, _) in paths.reach(start).items():
                where = f"{self.ssd.name}: <Connection {_label(start)} -> {_label(end)}>"
                yield (f"{'_'.join(start[0])}.{start[1]}", f"{'_'.join(end[0])}.{end[1]}", factor, offset, where)

    def _transformation(self, path, c):
        """(factor, offset) of a connection: its LinearTransformation, then the conversion from the start
        connector's unit to the end connector's unless suppressUnitConversion (SSP 1.0: "in addition")."""
        linear = c.find(_q(SSC, "LinearTransformation"))
        factor, offset = (self.number(linear, "factor", 1.0), self.number(linear, "offset", 0.0)) \
            if linear is not None else (1.0, 0.0)
        start = self._unit(path, c.get("startElement"), c.get("startConnector"))
        end = self._unit(path, c.get("endElement"), c.get("endConnector"))
        if c.get("suppressUnitConversion") in ("true", "1") or not (start and end and start != end):
            return factor, offset
        f, o = self._conversion(start, end, c)
        return (f * factor, f * offset + o) if linear is not None else (f, o)

    def _unit(self, path, element, connector):
        """The unit of a component's connector, or of a nested system's (element is the system)."""
        found = self.kinds.get((path, element, connector)) or self.kinds.get((path + (element,), None, connector))
        return found[2] if found else None

    def _conversion(self, unit, to, element):
        """(factor, offset) from ``unit`` to ``to`` by the SSD's ssc:Units."""
        base = [self.units.get(u) for u in (unit, to)]
        if any(b is None for b in base):
            self.fail(element, f"converts '{unit}' to '{to}', but the SSD's Units do not define "
                               f"'{unit if base[0] is None else to}'")
        keys = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
        if [self.number(base[0], k, 0, int) for k in keys] != [self.number(base[1], k, 0, int) for k in keys]:
            self.fail(element, f"connects '{unit}' to '{to}', which are not the same quantity")
        (fs, os_), (ft, ot) = ((self.number(b, "factor", 1.0), self.number(b, "offset", 0.0)) for b in base)
        return fs / ft, (os_ - ot) / ft

    # --- parameters ---------------------------------------------------------------------------
    def _bindings(self, element, path, name):
        for binding in _children(element, "ParameterBindings"):
            if binding.get("sourceBase", "SSD") != "SSD":
                self.fail(binding, "with sourceBase='component' is not supported; give the source relative to the SSD")
            inline = binding.find(_q(SSD, "ParameterValues"))
            pset = inline.find(_q(SSV, "ParameterSet")) if inline is not None else None
            if pset is None:
                if not binding.get("source"):
                    self.fail(binding, "has neither a source nor inline ParameterValues")
                pset = _parse(self._resource(binding, binding.get("source")), f"{self.origin}: {binding.get('source')}")
            mapping = self._mapping(binding)
            prefix = binding.get("prefix", "")
            for parameter in pset.iter(_q(SSV, "Parameter")):
                target = prefix + parameter.get("name")
                value, unit = self._value(parameter)
                if target in mapping:
                    target, (factor, offset) = mapping[target]
                    value = factor * value + offset if (factor, offset) != (1.0, 0.0) else value
                self._bind(path, name, target, value, unit, parameter)

    def _mapping(self, binding):
        mapping = binding.find(_q(SSD, "ParameterMapping"))
        if mapping is None:
            return {}
        tree = mapping.find(_q(SSM, "ParameterMapping"))
        if tree is None:
            if not mapping.get("source"):
                self.fail(mapping, "has neither a source nor an inline ssm:ParameterMapping")
            tree = _parse(self._resource(mapping, mapping.get("source")), f"{self.origin}: {mapping.get('source')}")
        out = {}
        for entry in tree.iter(_q(SSM, "MappingEntry")):
            transform = [t for t in entry if _local(t.tag).endswith("Transformation")]
            if transform and _local(transform[0].tag) != "LinearTransformation":
                self.fail(entry, f"with {_local(transform[0].tag)} is not supported")
            linear = (self.number(transform[0], "factor", 1.0), self.number(transform[0], "offset", 0.0)) \
                if transform else (1.0, 0.0)
            out[entry.get("source")] = (entry.get("target"), linear)
        return out

    def _value(self, parameter):
        typed = [c for c in parameter if c.tag.startswith("{" + SSV + "}")]
        if not typed or _local(typed[0].tag) not in _VALUES:
            self.fail(parameter, f"has a {_local(typed[0].tag) if typed else 'missing'} value; Real, Integer, "
                                 f"Boolean and String values are supported")
        kind, text = _local(typed[0].tag), typed[0].get("value")
        try:
            value = TYPES[kind].parse(text)
        except (TypeError, ValueError):
            value = math.nan
        if isinstance(value, float) and not math.isfinite(value):      # as JSON, no NaN or infinity
            self.fail(parameter, f"has the value {text!r}, which is not a {'finite ' * (kind == 'Real')}{kind}")
        return value, typed[0].get("unit")

    def _bind(self, path, element, target, value, unit, parameter):
        """A value for a connector: of a component; of a system (it flows along the connections from
        that connector); or, bound to a system, ``element.connector`` below it."""
        if element is None and (path, None, target) not in self.kinds and "." in target and len(path) < MAX_NESTING:
            head, rest = target.split(".", 1)
            if "_".join(path + (head,)) in self.components:
                return self._bind(path, head, rest, value, unit, parameter)
            return self._bind(path + (head,), None, rest, value, unit, parameter)
        if element is None:
            if (path, None, target) not in self.kinds:
                self.fail(parameter, f"binds '{target}', which is no connector of system '{'.'.join(path) or 'top'}'")
            self.system_values.append(((path, target), value, unit, parameter))
            return
        if (path, element, target) in self.kinds:
            connector_unit = self._unit(path, element, target)
            if unit and connector_unit and unit != connector_unit and isinstance(value, float):
                factor, offset = self._conversion(unit, connector_unit, parameter)
                value = factor * value + offset
        self.parameters["_".join(path + (element,)), target] = value

    def _system_values(self, paths):
        """Values bound to system connectors, carried along the connections to the components' connectors."""
        for start, value, unit, parameter in self.system_values:
            if not (reached := paths.reach(start)):
                self.fail(parameter, f"binds system connector '{start[1]}', which is connected to no component")
            for (path, connector), ((factor, offset), _, _) in reached.items():
                scaled = factor * value + offset if isinstance(value, float) else value
                self._bind(path[:-1], path[-1], connector, scaled, unit, parameter)

    # --- files, experiment, this master's annotations ---------------------------------------------
    def _resource(self, element, uri):
        """The file a source attribute names: a relative URI (from the SSD's folder) or a file: URI, inside the SSP."""
        parsed = urlparse(uri or "")
        if parsed.scheme not in ("", "file") or not uri:
            self.fail(element, f"has source '{uri}'; only files inside the SSP (relative URIs) or file: URIs are "
                               f"supported")
        path = (self.ssd.parent / unquote(parsed.path)).resolve()     # an absolute path stays itself
        if not path.is_relative_to(self.root.resolve()):
            self.fail(element, f"has source '{uri}', which is outside the SSP ({path}); an SSP carries its files: "
                               f"copy it into the SSP's resources/ and give its relative URI")
        if not path.is_file():
            self.fail(element, f"has source '{uri}', which is not in the SSP ({path} not found)")
        return path

    def _experiment(self):
        default = self.tree.find(_q(SSD, "DefaultExperiment"))
        exp = {}
        if default is not None:
            for key, attribute in (("start", "startTime"), ("stop", "stopTime")):
                if default.get(attribute) is not None:
                    exp[key] = self.number(default, attribute)
            fixed = [e for e in default.iter() if _local(e.tag) == "FixedStepAlgorithm" and e.tag.startswith(
                "{" + OSP + "}")]
            if fixed and fixed[0].get("baseStepSize"):
                exp["step"] = self.number(fixed[0], "baseStepSize")
            ours = self._settings(default, "Experiment")
            if ours.get("algorithm") is not None:
                exp["algorithm"] = ours.get("algorithm")
            for key, kind in (("loop_tolerance", float), ("loop_max_iterations", int)):
                if ours.get(key) is not None:
                    exp[key] = self.number(ours, key, kind=kind)
            if ours.get("order"):
                exp["order"] = ours["order"].split()
        return exp

    def _settings(self, element, kind):
        """This master's annotation ``kind`` on ``element`` (ssp_export writes it), or an empty one."""
        for annotation in (element.iter(_q(SSC, "Annotation")) if element is not None else ()):
            if annotation.get("type") == COSIM:
                found = annotation.find(_q(COSIM, kind))
                if found is not None:
                    return found
        return ElementTree.Element(_q(COSIM, kind))


def _parse(path, where):
    """The root element of an XML file (a regular file of at most bounded.MAX_XML_BYTES), refusing DOCTYPE and
    entity declarations in any encoding (no external entities, no entity expansion)."""
    try:
        return bounded.parse_xml(bounded.read_bytes(path, bounded.MAX_XML_BYTES))
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read: {exc.strerror}") from None
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _children(element, tag):
    """The children of element's ssd:``tag`` child (none when it is absent)."""
    found = element.find(_q(SSD, tag))
    return list(found) if found is not None else []


def _local(tag):
    return tag.rsplit("}", 1)[-1]

