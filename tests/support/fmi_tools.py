"""Where the two independent FMI importers of shared/tools are: shared/ lies beside the checkout (CI's clone,
the main work tree) or one folder further up (a git worktree under a folder of its own)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = next((p for p in (ROOT.parent / "shared" / "tools" / "bin", ROOT.parents[1] / "shared" / "tools" / "bin")
            if p.exists()), ROOT.parent / "shared" / "tools" / "bin")
FMUSIM = BIN / "fmusim"                      # the FMI reference importer (FMI 1.0-3.0, CS and ME)
CHECKER = BIN / "fmuCheck.linux64"           # the FMU Compliance Checker (FMI 2.0)
