"""Rebuild @NAME@.fmu from its source in this folder (controller.toml names it), with
flexpm-cosim's builders: `python build.py`. A rebuilt FMU is run in a fresh process."""
import sys
from pathlib import Path

import cosim

if __name__ == "__main__":
    try:
        fmu = cosim.build_controller(Path(__file__).resolve().parent)
    except cosim.BuildError as exc:
        print(f"build.py: error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(f"built {fmu}")
