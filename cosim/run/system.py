"""The system structure: components, connections checked against the model descriptions, and
the order in which values must be exchanged.

All problems are collected and reported at once; a connection problem names both ends.
The exchange order comes from the declared output dependencies: an edge A -> B exists when an
output of A feeds an input of B that some output of B depends on directly.  Strongly connected
groups of such edges are algebraic loops.  Where the dependencies leave the order open, the
explicit ``experiment.order`` decides, then the order in which the description declares the
components.
"""
import heapq
import math
import re
from dataclasses import dataclass

from ..errors import ConfigError, did_you_mean
from ..fmi.factory import tolerance
from ..fmi.value_types import REAL, TYPES, can_feed, feeds

_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>[0-9, ]+)\]$")
SOURCE_CAUSALITIES = ("output", "parameter", "calculatedParameter", "structuralParameter")
SETTABLE_CAUSALITIES = ("parameter", "input", "structuralParameter")


@dataclass(frozen=True)
class Link:
    source: tuple   # (component, FMU variable name)
    target: tuple
    factor: float
    offset: float
    where: str

    @property
    def label(self):
        return f"{self.source[0]}.{self.source[1]} -> {self.target[0]}.{self.target[1]}"


class SystemStructure:
    """A checked system: links by variable, start values by FMU variable name, recorded variables,
    exchange order and loops.  The system description itself is left as written."""

    def __init__(self, system, files):
        self.system = system
        self.warnings = []
        problems = []
        #: component name -> FmuFile, FMI 3.0 arrays sized by the structural parameters the description sets
        self.files = {name: f.configured(self._structural(name, f), f"$.components.{name}: ")
                      for name, f in files.items()}
        self.warnings += [f"component '{name}': {w}" for name, f in files.items()
                          for w in getattr(f, "warnings", ())]
        self.links = self._links(problems)
        self.start_values = self._start_values(problems)   # component -> {FMU variable: value}
        self.recorded = self._recorded(problems)
        if problems:
            raise ConfigError(f"{system.name} [{system.variant}]: {len(problems)} problem(s) with the "
                              f"components and connections", problems)
        self.inputs = {c: [] for c in system.components}      # in one pass: components x links was quadratic
        for link in self.links:
            if link.target[0] in self.inputs:
                self.inputs[link.target[0]].append(link)
        #: (component, FMU variable) of the inputs the variant left without a source on purpose -> why
        self.left_open = {t: why for ref, why in system.left_open.items()
                          for t in self.resolve(ref, "", [])}
        for name, f in self.files.items():
            connected = {l.target[1] for l in self.inputs[name]}
            for v in f.variables.values():
                if v.causality == "input" and v.name not in connected and (name, v.name) not in self.left_open:
                    start = self.start_values[name].get(v.name, v.start)
                    self.warnings.append(f"{system.variant}: input {name}.{v.name} is not connected: it keeps its "
                                         f"start value {start if start is not None else '(none)'}")
        self.groups, self.loops = self._exchange_order()
        self.order = [c for g in self.groups for c in g]
        #: component -> (tolerance, where it comes from): what each co-simulation FMU is given
        self.tolerances = {name: tolerance(f, system.components[name]) for name, f in self.files.items()}

    def _structural(self, name, fmu_file):
        """The structural parameters (FMI 3.0) the description sets for a component, as FMU names; a value
        of the wrong type is left out here and reported with the other start values."""
        comp = self.system.components[name]
        values = {}
        for key, value in comp.parameters.items():
            v = fmu_file.variables.get(fmu_name(comp.aliases, key))
            if v is not None and v.causality == "structuralParameter" and TYPES[v.type].accepts(value):
                values[v.name] = value
        return values

    # --- names --------------------------------------------------------------------------
    def resolve(self, ref, where, problems):
        """'comp.var' (a scalar, or a vector name meaning every var[i]) -> list of (comp, FMU variable)."""
        return resolve(self.files, self.system.components, ref, where, problems)

    def _links(self, problems):
        links, source_of = [], {}
        for c in self.system.connections:
            sources = self.resolve(c.source, c.where + ".from", problems)
            targets = self.resolve(c.target, c.where + ".to", problems)
            if not sources or not targets:
                continue
            if len(sources) != len(targets):
                problems.append(f"{c.where}: '{c.source}' has {len(sources)} element(s) but '{c.target}' has "
                                f"{len(targets)}; connect vectors of equal length or single elements")
                continue
            for s, t in zip(sources, targets):
                link = Link(s, t, c.factor, c.offset, c.where)
                problems += self._link_problems(link, c)
                if t in source_of:
                    problems.append(f"{c.where}: input {t[0]}.{t[1]} already has a source "
                                    f"({source_of[t].label}, {source_of[t].where}); an input takes exactly one")
                else:
                    source_of[t] = link
                links.append(link)
        return links

    def _link_problems(self, link, c):
        sv = self.files[link.source[0]].variables[link.source[1]]
        tv = self.files[link.target[0]].variables[link.target[1]]
        what = f"{c.where} ({link.label})"
        problems = []
        if sv.causality not in SOURCE_CAUSALITIES:
            problems.append(f"{what}: the source is an {sv.causality}, not an output or parameter; "
                            f"swap 'from' and 'to' if it was meant the other way")
        if tv.causality != "input":
            problems.append(f"{what}: the target is an {tv.causality}, not an input")
        if not can_feed(sv.type, tv.type):
            problems.append(f"{what}: type mismatch, {sv.type} -> {tv.type}; {_feeds(sv.type)}")
        elif TYPES[tv.type] is not REAL and (link.factor != 1.0 or link.offset != 0.0):
            problems.append(f"{what}: \"factor\" and \"offset\" convert only into a Real (Float64) input "
                            f"(this is {tv.type}); remove them")
        su, tu = sv.unit or "", tv.unit or ""
        converted = link.factor != 1.0 or link.offset != 0.0
        if su != tu and su and tu:
            known = self._conversion(link, su, tu)
            if known == (1.0, 0.0):
                pass                      # one unit under two names
            elif not converted:
                hint = ""
                if known:
                    hint = f" (from the FMUs' unit definitions: \"factor\": {known[0]!r}"
                    hint += f", \"offset\": {known[1]!r})" if known[1] else ")"
                problems.append(f"{what}: unit mismatch, '{su}' -> '{tu}'; declare the conversion with "
                                f"\"factor\" (and \"offset\") on the connection{hint}")
            elif known and not (math.isclose(link.factor, known[0], rel_tol=1e-9)
                                and math.isclose(link.offset, known[1], rel_tol=1e-9, abs_tol=1e-12)):
                problems.append(f"{what}: the declared conversion '{su}' -> '{tu}' (factor {link.factor!r}, "
                                f"offset {link.offset!r}) contradicts the FMUs' unit definitions (factor "
                                f"{known[0]!r}, offset {known[1]!r})")
        return problems

    def _conversion(self, link, su, tu):
        """(factor, offset) from unit su to tu by the FMUs' UnitDefinitions, or None when unknown."""
        base = []
        for comp, unit in ((link.source[0], su), (link.target[0], tu)):
            found = [u.baseUnit for u in self.files[comp].md.unitDefinitions if u.name == unit and u.baseUnit]
            if not found:
                return None
            base.append(found[0])
        exps = [tuple(getattr(b, k, 0) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")) for b in base]
        if exps[0] != exps[1]:
            return None
        (fs, os_), (ft, ot) = ((b.factor, b.offset) for b in base)
        return fs / ft, (os_ - ot) / ft

    def _start_values(self, problems):
        values = {}
        for name, comp in self.system.components.items():
            variables = self.files[name].variables
            values[name] = {fmu_name(comp.aliases, k): v for k, v in comp.parameters.items()}
            for key, value in comp.parameters.items():
                where = f"$.components.{name}.parameters.{key}"
                var = fmu_name(comp.aliases, key)
                if var not in variables:
                    problems.append(f"{where}: {_shape_hint(var, variables)}" if _shape_hint(var, variables) else
                                    f"{where}: component '{name}' has no variable '{var}'"
                                    f"{did_you_mean(var, variables)}")
                    continue
                v = variables[var]
                if v.causality not in SETTABLE_CAUSALITIES or v.variability == "constant":
                    problems.append(f"{where}: '{var}' is a {v.variability} {v.causality} and cannot be set")
                elif not TYPES[v.type].accepts(value):
                    problems.append(f"{where}: '{var}' is {v.type}; got {value!r}")
        return values

    def _recorded(self, problems):
        seen = {}
        for link in self.links:
            seen.setdefault(link.source, None)
        for i, ref in enumerate(self.system.record):
            for var in self.resolve(ref, f"$.outputs.variables[{i}]", problems):
                seen.setdefault(var, None)
        return list(seen)

    # --- dependency order ------------------------------------------------------------------
    def feedthrough(self, comp):
        """Inputs of ``comp`` that some output depends on directly (all inputs when undeclared)."""
        return self.files[comp].feedthrough()

    def _exchange_order(self):
        """Groups (loops or single components) in dependency order; where the dependencies leave a
        choice, the explicit ``experiment.order`` decides, then the declaration order."""
        names = list(self.system.components)
        through = {c: self.feedthrough(c) for c in names}
        edges = {c: set() for c in names}
        for link in self.links:
            if link.target[1] in through[link.target[0]]:
                edges[link.source[0]].add(link.target[0])
        explicit = [c for c in (self.system.experiment.order or []) if c in edges]
        rank = {c: i for i, c in enumerate(explicit + [c for c in names if c not in explicit])}
        groups = [sorted(g, key=rank.get) for g in _strongly_connected(names, edges)]
        groups = _topological(groups, edges, rank)
        loops = [g for g in groups if len(g) > 1 or g[0] in edges[g[0]]]
        order = [c for g in groups for c in g]
        for first, second in zip(explicit, explicit[1:]):
            if order.index(first) > order.index(second):
                direct = [l.label for l in self.links if l.source[0] == second and l.target[0] == first
                          and l.target[1] in through[first]]
                raise ConfigError(f"$.experiment.order puts '{first}' before '{second}', but '{first}' takes "
                                  f"outputs of '{second}' through direct feedthrough "
                                  f"({direct[0] if direct else 'via other components'}), so '{second}' must step "
                                  f"first; change the order (or use \"algorithm\": \"jacobi\", where it does "
                                  f"not matter)")
        return groups, loops

    def loop_variables(self, group):
        """The connections that close an algebraic loop, for messages."""
        members = set(group)
        return [l.label for l in self.links if l.source[0] in members and l.target[0] in members
                and l.target[1] in self.feedthrough(l.target[0])]


def resolve(files, components, ref, where, problems):
    """'comp.var' (a scalar, or a vector name meaning every var[i]) -> list of (comp, FMU variable), with
    ``files`` {component: FmuFile} and ``components`` the description's {component: ComponentSpec}."""
    comp, _, var = ref.partition(".")
    if comp not in files:
        problems.append(f"{where}: no component '{comp}'{did_you_mean(comp, files)}")
        return []
    variables = files[comp].variables
    var = fmu_name(components[comp].aliases, var)
    if var in variables:
        return [(comp, var)]
    elements = sorted((v for v in variables if _ELEMENT.match(v) and _ELEMENT.match(v)["base"] == var),
                      key=_element_key)
    if elements:
        return [(comp, v) for v in elements]
    names = {**{_ELEMENT.match(v)["base"]: 1 for v in variables if _ELEMENT.match(v)}, **variables}
    problems.append(f"{where}: component '{comp}' has no variable '{var}'{did_you_mean(var, names)}")
    return []


def fmu_name(aliases, name):
    """The FMU's name for a name used in the description; an alias of a vector maps its elements
    too ({"q0": "phi_start"}: q0[1] -> phi_start[1])."""
    if name in aliases:
        return aliases[name]
    element = _ELEMENT.match(name)
    if element and element["base"] in aliases:
        return f"{aliases[element['base']]}[{element['index']}]"
    return name


def _feeds(source):
    """What an output of type ``source`` may feed, for the type-mismatch message."""
    return f"a {source} output feeds {', '.join(feeds(source))} inputs (docs/interop.md: typed signals)"


def _shape_hint(var, variables):
    """Why a parameter name that the FMU lacks does not fit: a list for a scalar, a number for a vector,
    more elements than the vector has; None when the name is simply unknown."""
    element = _ELEMENT.match(var)
    base = element["base"] if element else var
    elements = [v for v in variables if _ELEMENT.match(v) and _ELEMENT.match(v)["base"] == base]
    if element and base in variables:
        return f"{base} is a scalar; give one number, not a list"
    if not element and elements:
        return f"{base} is a vector of {len(elements)}; give a list of {len(elements)} numbers"
    if element and elements:
        return f"{base} is a vector of {len(elements)} ({elements[0]} .. {elements[-1]}); {var} is not one of them"
    return None


def _element_key(name):
    return [int(i) for i in _ELEMENT.match(name)["index"].split(",")]


def _strongly_connected(nodes, edges):
    """Tarjan's algorithm, without recursion (a chain of 10^4 components is no RecursionError): the strongly
    connected groups, members in config order."""
    position = {v: i for i, v in enumerate(nodes)}
    index, low, stack, on_stack, groups = {}, {}, [], set(), []
    for root in (v for v in nodes if v not in index):
        work = [(root, None)]                  # (node, its successors still to visit): the recursion's frames
        while work:
            v, successors = work[-1]
            if successors is None:
                index[v] = low[v] = len(index)
                stack.append(v)
                on_stack.add(v)
                successors = iter(sorted(edges[v], key=position.__getitem__))
                work[-1] = (v, successors)
            for w in successors:
                if w not in index:
                    work.append((w, None))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    group = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        group.append(w)
                        if w == v:
                            break
                    groups.append(sorted(group, key=position.__getitem__))
    return groups[::-1]


def _topological(groups, edges, rank):
    """The groups in dependency order; of the groups that are ready, the best ranked goes first."""
    of = {c: i for i, g in enumerate(groups) for c in g}
    after = [set() for _ in groups]
    for a, targets in edges.items():
        after[of[a]] |= {of[b] for b in targets if of[b] != of[a]}
    waiting = [0] * len(groups)
    for targets in after:
        for j in targets:
            waiting[j] += 1
    ready = [(min(rank[c] for c in g), i) for i, g in enumerate(groups) if not waiting[i]]
    heapq.heapify(ready)
    ordered = []
    while ready:
        _, i = heapq.heappop(ready)
        ordered.append(groups[i])
        for j in after[i]:
            waiting[j] -= 1
            if not waiting[j]:
                heapq.heappush(ready, (min(rank[c] for c in groups[j]), j))
    return ordered
