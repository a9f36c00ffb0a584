"""Instructions per sample of the controllers' Python steps, counted by valgrind's callgrind.

Wall time on a shared machine moves by 20 % between runs; an instruction count does not. Each
controller is stepped at 10 kHz on the orbit of ``benchmarks/speed.py``'s ``controller_cost``
(``--steps`` and five times as many, the loop with ``step`` and without it, each in its own
``valgrind --tool=callgrind`` process with a fixed hash seed); the figure is

    ((with, 5n) - (with, n)) - ((without, 5n) - (without, n))  /  (4 n)

so that start-up, imports and set-up cancel. Compare two trees by running it under each
``PYTHONPATH``:

    python benchmarks/controller_instructions.py
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

_STEPPER = """
import sys
import numpy as np
from cosim.controllers.pid import DecentralizedPID
from cosim.controllers.vssvs import VSSVS


def main(cls, n, with_step):
    c = cls()
    c.name = "bench"
    c.instantiate(0.0, {})
    t = np.arange(n) * 1e-4
    q = np.stack([1e-5 * np.sin(300 * t), 1e-5 * np.cos(200 * t), 2e-5 * np.sin(50 * t)], 1)
    times, step, inp, h = t.tolist(), c.step, c.inp, 1e-4
    step(0.0, h)  # the first step (the VSSVS builds its law) in both counts
    if with_step:
        for k in range(n):
            inp[:] = q[k]
            step(times[k], h)
    else:
        for k in range(n):
            inp[:] = q[k]


main({"DecentralizedPID": DecentralizedPID, "VSSVS": VSSVS}[sys.argv[1]], int(sys.argv[2]),
     sys.argv[3] == "with")
"""


def _instructions(script: Path, cls: str, n: int, mode: str, tmp: Path) -> int:
    out = tmp / f"{cls}-{n}-{mode}.callgrind"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                    sys.executable, str(script), cls, str(n), mode], check=True,
                   capture_output=True, env={**os.environ, "PYTHONHASHSEED": "0"})
    return int(re.search(r"^summary: (\d+)", out.read_text(), re.M).group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--only", choices=["DecentralizedPID", "VSSVS"])
    args = parser.parse_args()
    n = args.steps
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "stepper.py"
        script.write_text(_STEPPER)
        for cls in [args.only] if args.only else ["DecentralizedPID", "VSSVS"]:
            ir = {(m, k): _instructions(script, cls, k, m, Path(tmp))
                  for m in ("with", "without") for k in (n, 5 * n)}
            step = (ir["with", 5 * n] - ir["with", n]) - (ir["without", 5 * n] - ir["without", n])
            print(f"{cls}: {step / (4 * n):.0f} instructions per sample "
                  f"(python benchmarks/controller_instructions.py, PYTHONPATH="
                  f"{os.environ.get('PYTHONPATH', '')})")


if __name__ == "__main__":
    main()
