"""Connections of an SSP joined end to end through the systems' connectors, in time linear in the
connections times the components' connectors they reach: each system connector's reach (the
component connectors behind it, with the composed transformation) is found once and reused.

A component connector reached twice from one start (two paths through the connectors, or a lattice of
them with 2^40 paths) would be an input with two sources: it is refused at once, naming both paths,
instead of being walked path by path.  Chains of more than MAX_HOPS system connectors, and cycles,
are refused too."""

#: Most system connectors a connection may pass through (a cycle is reported as one).
MAX_HOPS = 200


def label(end):
    """An end (system path, connector) as written in messages: sys.element.connector."""
    return ".".join(end[0] + (end[1],))


class Paths:
    """The graph of ``connections`` [(system path, ssd:Connection)]; ``transformation(path, connection)`` gives
    its (factor, offset), ``is_component(path)`` tells a component's connector from a system's, and
    ``fail(element, problem)`` raises the importer's ConfigError."""

    def __init__(self, connections, transformation, is_component, fail):
        self.is_component, self.fail, self.label = is_component, fail, label
        self.edges = {}     # start -> [(end, (factor, offset), connection)]; an end is (system path, connector)
        for path, c in connections:
            start = (path + ((c.get("startElement"),) if c.get("startElement") else ()), c.get("startConnector"))
            end = (path + ((c.get("endElement"),) if c.get("endElement") else ()), c.get("endConnector"))
            self.edges.setdefault(start, []).append((end, transformation(path, c), c))
        self._reach, self._open = {}, []

    def reach(self, start):
        """{component end: ((factor, offset), connection, via)} for every path from ``start``, in the order
        the connections are written (via: the system connectors passed, for messages)."""
        if start in self._reach:
            return self._reach[start]
        if start in self._open:
            cycle = " -> ".join(self.label(e) for e in self._open[self._open.index(start):] + [start])
            self.fail(None, f"connections through system connectors form a cycle: {cycle}")
        if len(self._open) >= MAX_HOPS:
            self.fail(None, f"a connection from {self.label(self._open[0])} passes more than {MAX_HOPS} system "
                            f"connectors; connect the components more directly")
        self._open.append(start)
        found = {}
        for end, (factor, offset), c in self.edges.get(start, []):
            if self.is_component(end[0]):
                far = {end: ((1.0, 0.0), c, ())}
            else:
                far = {e: ((f2, o2), c2, (end,) + via) for e, ((f2, o2), c2, via) in self.reach(end).items()}
            for e, ((f2, o2), c2, via) in far.items():
                if e in found:
                    paths = [" -> ".join(self.label(x) for x in (start,) + v + (e,)) for v in (found[e][2], via)]
                    self.fail(c2, f"input {self.label(e)} is reached twice from {self.label(start)} through system "
                                  f"connectors ({paths[0]}; {paths[1]}); an input takes exactly one source")
                found[e] = ((f2 * factor, f2 * offset + o2), c2, via)
        self._open.pop()
        self._reach[start] = found
        return found
