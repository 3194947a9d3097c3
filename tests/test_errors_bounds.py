"""Importers within bounds: inputs built to exhaust time, memory, the stack or the file system (a lattice of
SSP system connectors, 10^4 joints, a FIFO named arm.urdf, 10^5 problems, 3000 files that extend one
another, a 300-character variant name, bad numbers, references outside the SSP) end in one message and
exit code 2, found before anything big is read or built."""
import json
import os
import shutil

import pytest
from hypothesis import given, settings, strategies as st

from conformance.build import fmu
from cosim.description import bounded, ssp_import, ssp_paths
from errorfmus.cosimerr_harness import main, write_system
from fmus import arms
from test_errors_ssp import HANDWRITTEN, refused, ssp  # noqa: F401 (ssp: the fixture)

CONFIG = 2
NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


def _component(name, connectors):
    return (f'<ssd:Component name="{name}" source="resources/conf_cs.fmu"><ssd:Connectors>'
            + "".join(f'<ssd:Connector name="{c}" kind="{k}"><ssc:Real/></ssd:Connector>' for c, k in connectors)
            + "</ssd:Connectors></ssd:Component>")


def _connection(start, end, factor=None):
    (se, sc), (ee, ec) = start, end
    attrs = (f'startElement="{se}" ' if se else "") + f'startConnector="{sc}" ' + \
        (f'endElement="{ee}" ' if ee else "") + f'endConnector="{ec}"'
    linear = f'<ssc:LinearTransformation factor="{factor}"/>' if factor is not None else ""
    return f"<ssd:Connection {attrs}>{linear}</ssd:Connection>"


def nested_ssd(tmp_path, levels, names, links, bottom):
    """An SSP folder: component src (output y) beside system L1, which holds L2, ... down to L<levels>, which
    holds component sink (input u).  Every level has the input connectors ``names``; ``links`` are the
    connections (from, to) between a level's connectors and its child's; ``bottom`` those to sink.u."""
    def system(level):
        inner = system(level + 1) if level < levels else _component("sink", [("u", "input")])
        child = f"L{level + 1}" if level < levels else "sink"
        wires = links(child) if level < levels else bottom
        return (f'<ssd:System name="L{level}"><ssd:Connectors>'
                + "".join(f'<ssd:Connector name="{c}" kind="input"><ssc:Real/></ssd:Connector>' for c in names)
                + f"</ssd:Connectors><ssd:Elements>{inner}</ssd:Elements><ssd:Connections>"
                + "".join(_connection(*w) for w in wires) + "</ssd:Connections></ssd:System>")
    top = "".join(_connection(("src", "y"), ("L1", c)) for c in names)
    text = (f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription version="1.0" name="lattice" '
            f'{NS}><ssd:System name="top"><ssd:Elements>{_component("src", [("y", "output")])}{system(1)}'
            f'</ssd:Elements><ssd:Connections>{top}</ssd:Connections></ssd:System>'
            f'<ssd:DefaultExperiment startTime="0.0" stopTime="1.0"><ssd:Annotations>'
            f'<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
            f'<osp:FixedStepAlgorithm baseStepSize="0.1"/></osp:Algorithm></ssc:Annotation></ssd:Annotations>'
            f'</ssd:DefaultExperiment></ssd:SystemStructureDescription>')
    folder = tmp_path / "lattice"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(fmu("cs"), folder / "resources" / "conf_cs.fmu")
    (folder / "SystemStructure.ssd").write_text(text)
    return folder


# --- SSP: the connector graph -------------------------------------------------------------------
def test_ssp_lattice_of_system_connectors_is_refused_at_once(capsys, tmp_path):
    """160 connections through 40 levels of two connectors each: 2^40 paths from src.y to sink.u. They
    were walked one by one (past 2.8 GB); now the second path found is the error."""
    folder = nested_ssd(tmp_path, 40, ["a", "b"], lambda child: [((None, s), (child, e)) for s in "ab" for e in "ab"],
                        [((None, "a"), ("sink", "u")), ((None, "b"), ("sink", "u"))])
    err = refused(capsys, folder)
    deep = ".".join(f"L{i}" for i in range(1, 40))
    assert (f"SystemStructure.ssd: <Connection> input {deep}.L40.sink.u is reached twice from {deep}.a through system "
            f"connectors ({deep}.a -> {deep}.L40.a -> {deep}.L40.sink.u; {deep}.a -> {deep}.L40.b -> "
            f"{deep}.L40.sink.u); an input takes exactly one source") in err


def test_ssp_deep_chain_of_system_connectors_is_joined(capsys, tmp_path):
    """40 nested systems, a factor of 2 on each of the 39 links between them: one connection src.y -> sink.u
    with the factor 2^39 (exact)."""
    folder = nested_ssd(tmp_path, 40, ["a"], lambda child: [((None, "a"), (child, "a"), 2.0)],
                        [((None, "a"), ("sink", "u"))])
    system = ssp_import.load(folder).system()
    sink = "_".join(f"L{i}" for i in range(1, 41)) + "_sink"
    assert [(c.source, c.target, c.factor) for c in system.connections] == [("src.y", f"{sink}.u", 2.0 ** 39)]
    assert main(capsys, folder, "--validate")[0] == 0


def test_ssp_systems_nested_too_deeply(capsys, tmp_path):
    folder = nested_ssd(tmp_path, ssp_import.MAX_NESTING + 1, ["a"], lambda child: [((None, "a"), (child, "a"))],
                        [((None, "a"), ("sink", "u"))])
    assert f"is nested {ssp_import.MAX_NESTING + 1} systems deep, more than {ssp_import.MAX_NESTING}; flatten " \
           f"the systems" in refused(capsys, folder)


def test_ssp_cycle_of_system_connectors(capsys, ssp):
    folder = ssp('<ssd:Connection startConnector="in" endElement="scale" endConnector="u"/>',
                 '<ssd:Connection startConnector="in" endConnector="out"/>'
                 '<ssd:Connection startConnector="out" endConnector="in"/>')
    assert "connections through system connectors form a cycle: sensors.out -> sensors.in -> sensors.out" in \
        refused(capsys, folder)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 6), st.data())
def test_ssp_paths_match_walking_every_path(levels, data):
    """Paths.reach against the path-by-path walk it replaces, on random layered graphs of system connectors
    (two connectors per level, random links, factors and offsets): the same ends, transformations and order,
    or the refusal exactly where a walk finds an end twice."""
    links = {lv: data.draw(st.lists(st.tuples(st.sampled_from("ab"), st.sampled_from("ab"),
                                              st.sampled_from([1.0, 2.0, -0.5]), st.sampled_from([0.0, 1.0])),
                                    max_size=4, unique_by=lambda t: t[:2])) for lv in range(levels)}
    comp = {("c",), ("d",)}
    connections = []
    for lv, wires in links.items():
        for s, e, f, o in wires:
            connections.append((((f"L{lv}",), s), ((f"L{lv + 1}",) if lv + 1 < levels else ("c",),
                                                   e if lv + 1 < levels else "u" + e), (f, o)))

    class Connection(dict):
        pass

    graph = [((), Connection(startElement=s[0][0], startConnector=s[1], endElement=e[0][0], endConnector=e[1],
                             t=t)) for s, e, t in connections]

    def walk(start):
        for (s, e, t) in connections:
            if s == start:
                if e[0] in comp:
                    yield e, t
                else:
                    yield from ((far, (f2 * t[0], f2 * t[1] + o2)) for far, (f2, o2) in walk(e))

    class Refused(Exception):
        pass

    def fail(element, problem):
        raise Refused(problem)

    paths = ssp_paths.Paths(graph, lambda path, c: c["t"], lambda path: path in comp, fail)
    for start in [((("L0",)), "a"), ((("L0",)), "b")]:
        walked = list(walk(start))
        ends = [e for e, _ in walked]
        try:
            reached = paths.reach(start)
        except Refused as exc:
            assert len(set(ends)) < len(ends) and "is reached twice" in str(exc)
            return
        assert len(set(ends)) == len(ends)
        assert [(e, t) for e, (t, _, _) in reached.items()] == walked


# --- SSP: numbers, encodings, files ------------------------------------------------------------
@pytest.mark.parametrize("old, new, named", [
    ('factor="-2.0"', 'factor="abc"', "<LinearTransformation> has factor='abc', which is not a finite number"),
    ('stopTime="1.0"', 'stopTime="soon"', "<DefaultExperiment> has stopTime='soon', which is not a finite number"),
    ('baseStepSize="0.1"', 'baseStepSize="INF"', "<FixedStepAlgorithm> has baseStepSize='INF', which is not a finite"),
    ('<ssc:BaseUnit m="1" factor="0.001"/>', '<ssc:BaseUnit m="1.5" factor="0.001"/>',
     "<BaseUnit> has m='1.5', which is not a finite integer"),
    ('<ssc:BaseUnit m="1" factor="0.001"/>', '<ssc:BaseUnit m="1" factor="NaN"/>',
     "<BaseUnit> has factor='NaN', which is not a finite number"),
])
def test_ssp_bad_number_names_the_attribute(capsys, ssp, old, new, named):
    """Every number of an SSD read as one, or exit 2 naming the element and attribute (was ValueError, exit 1)."""
    assert named in refused(capsys, ssp(old, new))


@pytest.mark.parametrize("value", ["1e999", "nan", "-INF"])
def test_ssp_parameter_value_not_finite(capsys, ssp, value):
    """A Real parameter of 1e999 or NaN was accepted (a JSON description refuses them)."""
    folder = ssp('<ssv:Parameter name="slope"><ssv:Real value="1.0"/>',
                 f'<ssv:Parameter name="slope"><ssv:Real value="{value}"/>')
    assert f"<Parameter 'slope'> has the value '{value}', which is not a finite Real" in refused(capsys, folder)


def test_ssp_in_utf16_with_a_doctype_is_refused(capsys, ssp):
    """The DOCTYPE refusal reads the document in its own encoding: UTF-16 passed a search for b'<!DOCTYPE'."""
    folder = ssp('<ssd:SystemStructureDescription', '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
                 '<ssd:SystemStructureDescription')
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(ssd.read_text().replace('encoding="UTF-8"', 'encoding="UTF-16"').encode("utf-16"))
    assert "SystemStructure.ssd: declares a DTD (<!DOCTYPE>) or entities, which are refused" in refused(capsys, folder)


def test_ssp_in_utf16_is_read(capsys, ssp):
    folder = ssp('encoding="UTF-8"', 'encoding="UTF-16"')
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(ssd.read_text().encode("utf-16"))
    assert main(capsys, folder, "--validate")[0] == 0


@pytest.mark.parametrize("source", ["ABSOLUTE", "../outside/conf_cs.fmu", "file://ABSOLUTE"])
def test_ssp_source_outside_the_ssp_is_refused(capsys, ssp, tmp_path, source):
    """An SSP carries its files: a component from an absolute path or ../ would run an FMU the SSP does not
    ship (decided: refused, exit 2, rather than warned)."""
    outside = tmp_path / "outside" / "conf_cs.fmu"
    outside.parent.mkdir()
    shutil.copy(fmu("cs"), outside)
    source = source.replace("ABSOLUTE", str(outside))
    folder = ssp('<ssd:Component name="sink" type="application/x-fmu-sharedlibrary" source="resources/conf_cs.fmu"',
                 f'<ssd:Component name="sink" type="application/x-fmu-sharedlibrary" source="{source}"')
    assert (f"<Component 'sink'> has source '{source}', which is outside the SSP ({outside}); an SSP carries its "
            f"files: copy it into the SSP's resources/ and give its relative URI") in refused(capsys, folder)


def test_ssp_system_name_too_long_for_a_file_name(capsys, ssp):
    folder = ssp('<ssd:System name="handwritten">', f'<ssd:System name="{"s" * 300}">')
    assert "the name of the system, which names its results, 'ssssssssssssssssssssssss...' has 300 bytes; a name " \
           "that names files has at most 128: use a shorter one" in refused(capsys, folder)


# --- arms: URDF and JSON -------------------------------------------------------------------------
def planar_arm(folder, n):
    """An n-joint planar arm (JSON) and a system of its plant alone."""
    joints = [{"name": f"j{i}", "a": 0.1, "alpha": 0.0, "d": 0.0, "mass": 1.0, "com": [-0.05, 0.0, 0.0],
               "inertia": {"xx": 1e-4, "yy": 1e-3, "zz": 1e-3}} for i in range(n)]
    (folder / "arm.json").write_text(json.dumps({"name": f"arm{n}", "dh": "standard", "gravity": [0, -9.81, 0],
                                                 "joints": joints}))
    return write_system(folder, {"plant": {"fmu": "builtin:plant", "build": {"arm": "arm.json"}}})


def urdf_chain(n, links=None, joints=None):
    """A URDF of n revolute joints in a row (links l0..ln); ``links``/``joints``: their names instead."""
    links = links or [f"l{i}" for i in range(n + 1)]
    joints = joints or [f"j{i}" for i in range(n)]
    body = "".join(f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"/>'
                   f'</inertial></link>' for name in links)
    body += "".join(f'<joint name="{j}" type="revolute"><parent link="{links[i]}"/><child link="{links[i + 1]}"/>'
                    f'<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/></joint>' for i, j in enumerate(joints))
    return f'<robot name="chain">{body}</robot>'


@pytest.mark.parametrize("n", [arms.MAX_JOINTS + 1, 10_000])
def test_arm_with_too_many_joints(capsys, tmp_path, n):
    """10^4 joints ran --validate past 180 s and 9 GB (chain.Chain's generated code grows as n^2)."""
    code, _, err = main(capsys, planar_arm(tmp_path, n), "--validate")
    assert code == CONFIG
    assert f"  - $.joints: {n} moving joints, more than the {arms.MAX_JOINTS} an arm may have" in err


def test_urdf_with_too_many_joints(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(urdf_chain(10_000))
    with pytest.raises(arms.ConfigError) as info:
        arms.load(path)
    assert info.value.problems == [f"$.joints: 10000 moving joints, more than the {arms.MAX_JOINTS} an arm may have "
                                   f"(the dynamics' code, memory and time grow as n^2 and faster)"]


def test_urdf_duplicate_link_and_joint_names(tmp_path):
    """Two links of one name: the second won, silently; now both names are refused."""
    path = tmp_path / "arm.urdf"
    path.write_text(urdf_chain(3, links=["base", "a", "a", "c"], joints=["j", "j", "k"]))
    with pytest.raises(arms.ConfigError) as info:
        arms.load(path)
    assert info.value.problems == ['<link name="a">: 2 links have this name; names must be unique',
                                   '<joint name="j">: 2 joints have this name; names must be unique']


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
@pytest.mark.parametrize("name", ["arm.urdf", "arm.json"])
def test_arm_file_that_is_no_regular_file(tmp_path, kind, name):
    """A FIFO, /dev/zero or a folder named arm.urdf or arm.json: refused from its stat, before it is opened
    (a FIFO blocked the open, /dev/zero filled memory)."""
    path = tmp_path / name
    {"fifo": os.mkfifo, "device": lambda p: os.symlink("/dev/zero", p), "folder": os.mkdir}[kind](path)
    with pytest.raises(arms.ConfigError) as info:
        arms.load(path)
    assert info.value.problems == [f"the file is a {kind}, not a regular file".replace("a fifo", "a FIFO")]


def test_urdf_larger_than_the_limit_is_not_read(tmp_path, monkeypatch):
    """Its size is known from the stat: nothing is read (a sparse file of 64 GiB here)."""
    path = tmp_path / "arm.urdf"
    with open(path, "wb") as fh:
        fh.truncate(2 ** 36)
    monkeypatch.setattr(bounded.os, "open", lambda *a: pytest.fail("the file was opened"))
    with pytest.raises(arms.ConfigError) as info:
        arms.load(path)
    assert info.value.problems == [f"the file has {2 ** 36} bytes, more than the limit of {bounded.MAX_XML_BYTES} "
                                   f"(64 MiB)"]


def test_urdf_axis_of_huge_or_tiny_length(tmp_path):
    """An axis of length 1e200 overflowed the normalisation ("Eigenvalues did not converge", exit 1); one of
    1e-200 was "zero".  Both are the unit axis they point along: the same chain as xyz="0 0 1"."""
    unit = tmp_path / "unit.urdf"
    unit.write_text(urdf_chain(2))
    for scale in ("1e200", "1e-200", "1.7e308"):
        path = tmp_path / f"{scale}.urdf"
        path.write_text(urdf_chain(2).replace('<axis xyz="0 0 1"/>', f'<axis xyz="0 0 {scale}"/>'))
        assert arms.load(path)["joints"] == arms.load(unit)["joints"]


@pytest.mark.parametrize("key, value, named", [
    ("a", 1e200, "joint 3 (j2): its translation [1e+200, 0.0, 0.0] is beyond +-1e+09"),
    ("mass", 1e308, "joint 2 (j1): its mass [1e+308] is beyond +-1e+09"),
    ("com", [0.0, float("inf"), 0.0], None),
])
def test_arm_numbers_beyond_the_magnitude_bound(tmp_path, key, value, named):
    """A link of 1e200 m overflowed the generated dynamics to inf (NameError 'inf' in its code, exit 1);
    1e308 kg passed as "moves no inertia".  Infinity is refused by the JSON reader itself."""
    planar_arm(tmp_path, 3)
    data = json.loads((tmp_path / "arm.json").read_text())
    data["joints"][1][key] = value
    (tmp_path / "arm.json").write_text(json.dumps(data))
    with pytest.raises(arms.ConfigError) as info:
        arms.load(tmp_path / "arm.json")
    problem = info.value.problems[-1]
    if named:
        assert problem.startswith(named) and problem.endswith("(SI units: m, kg, kg.m2, N.m.s, N.m); check the units")
    else:
        assert problem == "$.joints[1].com[1]: inf is not a finite number within the range of a double; write a " \
                          "finite decimal number"


# --- the system description ----------------------------------------------------------------------
def test_problems_listed_at_most_fifty(capsys, tmp_path):
    """10^5 bad connections printed 30 MB of stderr: now the first 50 and a count (10^4 here: the schema check
    of 10^5 connections takes 20 s)."""
    path = write_system(tmp_path, {"a": {"fmu": "a.fmu"}},
                        [{"from": f"x{i}.y", "to": "a.u"} for i in range(10_000)])
    code, _, err = main(capsys, path, "--validate")
    lines = err.splitlines()
    assert code == CONFIG and len(lines) == 52, err[:2000]
    assert lines[0] == f"config error: {path}: 10000 problem(s) in the system description"
    assert lines[1].startswith("  - $.connections[0].from: no component 'x0'")
    assert lines[-1] == "  ... and 9950 more problem(s), not listed: fix these first"


def test_extends_chain_too_deep(capsys, tmp_path):
    """3000 files that extend one another: RecursionError (exit 1); now refused at bounded.MAX_EXTENDS."""
    write_system(tmp_path, {"a": {"fmu": "a.fmu"}}, name="d3000.json")
    for i in range(3000):
        (tmp_path / f"d{i}.json").write_text(json.dumps({"extends": f"d{i + 1}.json"}))
    code, _, err = main(capsys, tmp_path / "d0.json", "--validate")
    assert code == CONFIG
    assert f"$.extends: d{bounded.MAX_EXTENDS}.json is the description {bounded.MAX_EXTENDS + 1} in a chain of " \
           f"extends; at most {bounded.MAX_EXTENDS} may extend one another" in err
    assert len(err) < 20_000


def test_variant_name_too_long_for_a_file_name(capsys, tmp_path):
    """A 300-character variant name: OSError File name too long when its CSV was opened; now at load."""
    path = write_system(tmp_path, {"a": {"fmu": "a.fmu"}}, variants={"v" * 300: {}})
    code, _, err = main(capsys, path, "--validate")
    assert code == CONFIG
    assert "  - $.variants: the variant name 'vvvvvvvvvvvvvvvvvvvvvvvv...' has 300 bytes; a name that names files " \
           "has at most 128: use a shorter one" in err


# --- the command line ----------------------------------------------------------------------------
@pytest.mark.parametrize("command, args", [
    ("cosim.master", ["paper.json", "--ensemble", "2", "--workers", "0"]),
    ("cosim.master", ["paper.json", "--ensemble", "2", "--workers", "-3"]),
    ("cosim.sweep.cli", ["sweeps/friction.json", "--workers", "0"]),
])
def test_workers_not_positive(capsys, command, args):
    """--ensemble 2 --workers 0 exited 0, --workers -3 exit 1: now exit 2 from the argument check."""
    import importlib

    with pytest.raises(SystemExit) as info:
        importlib.import_module(command).parse_args(args)
    assert info.value.code == CONFIG
    assert f"error: --workers {args[-1]}: --workers N needs N >= 1 and applies to the local cluster only" in \
        capsys.readouterr().err


# --- the system: long chains of components ------------------------------------------------------
def test_chain_of_thousands_of_components(capsys, tmp_path):
    """2000 components in a chain (c_i.y -> c_i+1.u): the ordering's recursion ran out of stack near 1000
    (RecursionError, exit 1); now it is valid, in the chain's order."""
    n = 2000
    path = write_system(tmp_path, {f"c{i}": {"fmu": str(fmu("cs"))} for i in range(n)},
                        [{"from": f"c{i}.y", "to": f"c{i + 1}.u"} for i in range(n - 1)])
    code, out, err = main(capsys, path, "--validate", "-q")
    assert code == 0, err[:2000]
    assert " -> ".join(f"c{i}" for i in range(n)) in out


def _tarjan_recursive(nodes, edges):
    """The recursive Tarjan that cosim.run.system used before (the reference for its order)."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v], key=nodes.index):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            groups.append(sorted(group, key=nodes.index))

    for v in nodes:
        if v not in index:
            visit(v)
    return groups[::-1]


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=3 * n))))
def test_strongly_connected_without_recursion_matches_tarjan(graph):
    """The loop-based Tarjan gives the groups, and their order, of the recursive one (the order decides the
    Gauss-Seidel sequence, hence results bit for bit), and every group is mutually reachable."""
    from cosim.run.system import _strongly_connected

    n, pairs = graph
    nodes = [f"c{i}" for i in range(n)]
    edges = {v: set() for v in nodes}
    for a, b in pairs:
        edges[nodes[a]].add(nodes[b])
    groups = _strongly_connected(nodes, edges)
    assert groups == _tarjan_recursive(nodes, edges)
    reach = {v: {v} for v in nodes}
    for _ in nodes:
        for v in nodes:
            reach[v] |= {x for w in edges[v] for x in reach[w]}
    assert all(a in reach[b] and b in reach[a] for g in groups for a in g for b in g)
    assert sorted(v for g in groups for v in g) == sorted(nodes)
