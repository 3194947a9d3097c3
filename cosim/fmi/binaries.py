"""An FMU's binary for this platform: refused before it is loaded when it is not a shared library for this
machine, and what to say when there is none (cosim.fmi.loader.FmuFile)."""
import os

import fmpy

from ..errors import FmuError

#: ELF machine numbers of the platforms fmpy knows, for a binary built for another one.
ELF_MACHINES = {3: "x86 (32 bit)", 62: "x86-64", 40: "ARM (32 bit)", 183: "AArch64", 243: "RISC-V"}


def advice(fmu_file, platform):
    """What the FMU has instead, and how to get a binary for this platform."""
    folder = fmu_file.unzip_dir / "binaries"
    platforms = sorted({p.parent.name for p in folder.glob("*/*")}) if folder.exists() else []
    has = f"the FMU has binaries for {', '.join(platforms)} only" if platforms else "the FMU has no binaries"
    if any((fmu_file.unzip_dir / "sources").glob("*.c")):
        return (f"{has}, but it ships its C sources: build the {platform} binary into it with fmpy, "
                f"python -c \"from fmpy.util import compile_platform_binary; "
                f"compile_platform_binary('{fmu_file.path}')\"")
    return f"{has} and no sources; export it for {platform}"


def check_elf(path, binary, platform):
    """On Linux, a binary that is not a shared library for this machine is refused before it is loaded
    (``platform``: its folder under binaries/, which FMI 2.0 and 3.0 name differently)."""
    if not fmpy.platform.startswith("linux"):
        return
    with open(binary, "rb") as f:
        header = f.read(20)
    if header[:4] != b"\x7fELF":
        raise FmuError(f"{path}: binaries/{platform}/{binary.name} is not an ELF shared library; export the FMU "
                       f"for {platform}")
    machine = int.from_bytes(header[18:20], "little" if header[5] == 1 else "big")
    bits = 64 if header[4] == 2 else 32
    expected = 62 if os.uname().machine == "x86_64" else None
    if (expected is not None and machine != expected) or bits != (64 if fmpy.platform.endswith("64") else 32):
        raise FmuError(f"{path}: binaries/{platform}/{binary.name} is built for "
                       f"{ELF_MACHINES.get(machine, f'machine {machine}')} ({bits} bit), not for this machine "
                       f"({os.uname().machine}); export the FMU for {platform}")
