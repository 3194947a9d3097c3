"""The forwarded FMI functions of fmus/pyloader: ``forwarded.h``, written at build time from the FMI
headers fmpy ships and the functions pythonfmu's (or pythonfmu3's) binary exports.

Each exported function gets a pointer into pythonfmu's binary, looked up by ``pyloader_bind``.  Each
one that takes the instance first and returns a status (or nothing) is defined here: for a NULL instance,
or where the FMU cannot run, it returns an error (or does nothing); otherwise it gives the calling thread a
lasting Python thread state and calls pythonfmu's function.  The FMI layer (fmi2.c, fmi3.c) defines the
others (instantiate, version) and those of ``LAYER``, so the front exports exactly what pythonfmu's binary
does.
"""
import re
import subprocess
from pathlib import Path

#: ``typedef RESULT fmiXNameTYPE(PARAMETERS);`` in fmiXFunctionTypes.h
FUNCTION_TYPE = re.compile(r"typedef\s+([\w\s*]+?)\s*\b(fmi[23]\w+)TYPE\s*\(([^;]*?)\)\s*;", re.S)
COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
#: The functions with an instance that the FMI layer defines itself: FMI 2.0's Real values and step take
#: the fast path of fastcalls.c, which must know when pythonfmu makes (reset) or drops (free) a slave.
LAYER = {2: ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep", "fmi2Reset", "fmi2FreeInstance"), 3: ()}


def function_types(header):
    """{function: (result type, [parameter declarations])} of the function types in ``header``."""
    text = COMMENT.sub(" ", Path(header).read_text(encoding="utf-8"))
    return {name: (" ".join(result.split()), [" ".join(p.split()) for p in params.split(",") if p.strip() != "void"])
            for result, name, params in FUNCTION_TYPE.findall(text)}


def exported(binary, prefix):
    """The names of the functions that start with ``prefix`` and that the shared library ``binary`` exports
    (``nm -D``; OSError where there is no nm)."""
    listing = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                             check=True).stdout
    return sorted({fields[-1] for fields in map(str.split, listing.splitlines())
                   if fields and fields[-1].startswith(prefix)})


def named(declaration, index):
    """(declaration, its parameter's name); an unnamed parameter (``fmi2Byte[]``) is named ``pINDEX``."""
    words = [w for w in re.findall(r"\w+", declaration) if w not in ("const", "volatile")]
    if len(words) > 1:
        return declaration, words[-1]
    array = declaration.endswith("[]")
    return f"{declaration[:-2] if array else declaration} p{index}{'[]' if array else ''}", f"p{index}"


def forwarded_header(header, functions, fmi):
    """The text of forwarded.h for the FMI ``fmi`` functions ``functions``, typed from ``header``."""
    types = function_types(header)
    unknown = [f for f in functions if f not in types]
    if unknown:
        raise ValueError(f"{header} declares no {', '.join(unknown)}")
    instance, status = f"fmi{fmi}Component" if fmi == 2 else "fmi3Instance", f"fmi{fmi}Status"
    lines = ["/* Written by fmus/pyloader/forwarding.py: do not edit. */", "#include <dlfcn.h>", "",
             "#define PYTHONFMU_FUNCTIONS(X) " + " ".join(f"X({f})" for f in functions),
             "#define INNER(name) static name##TYPE *inner_##name;", "PYTHONFMU_FUNCTIONS(INNER)", "",
             "const char *pyloader_bind(void *inner) {",
             "#define BIND(name) if (!(inner_##name = (name##TYPE *)dlsym(inner, #name))) return #name;",
             "    PYTHONFMU_FUNCTIONS(BIND)", "    return NULL;", "}"]
    for name in functions:
        result, parameters = types[name]
        if not parameters or not parameters[0].startswith(instance + " ") or result not in (status, "void") \
                or name in LAYER[fmi]:
            continue                                                    # defined by the FMI layer
        parameters, names = zip(*(named(p, i) for i, p in enumerate(parameters)))
        error, call = ("", "") if result == "void" else (f" fmi{fmi}Error", "return ")
        lines += ["", f"{result} {name}({', '.join(parameters)}) {{",
                  f"    if (!{names[0]} || !pyloader_ready) return{error};", "    PYLOADER_ATTACH();",
                  f"    {call}inner_{name}({', '.join(names)});", "}"]
    return "\n".join(lines) + "\n"
