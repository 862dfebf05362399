"""Whether a run's numbers depend on how this CPU's libraries dispatch (issue 33, item 2).

torch, MKL, oneDNN and the C library each pick their kernels for the CPU they find. Another
machine picks others, and they may round otherwise. This tool imitates those choices on one
machine, through the variables the libraries read at start-up:

* ``ATEN_CPU_CAPABILITY=default``: torch's vectorised kernels without AVX2 or AVX-512;
* ``MKL_ENABLE_INSTRUCTIONS=SSE4_2``: MKL's BLAS for a CPU without AVX;
* ``DNNL_MAX_CPU_ISA=SSE41``: oneDNN's kernels likewise;
* ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``: the C library's maths without AVX2 and FMA.

Each short run is trained once as this machine would, then once under each imitation, and
its ``metrics.csv`` (the wall clock aside) compared with the first: the table says which
dispatch enters which run's numbers, and where first. ``--mode reproducible`` runs the same
with ``reproducible=true``, which sets the variables that pin them (:mod:`ber_torchrl.origin`).

    python -m ber_torchrl.validation.cpu_dispatch [--out DIR] [--mode plain|reproducible]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ber_torchrl.branch import completed_epochs, first_difference

ROOT = Path(__file__).resolve().parents[2]
#: The ways another CPU would dispatch, as the variables that imitate them here.
DISPATCH = {
    "torch_default": {"ATEN_CPU_CAPABILITY": "default"},
    "mkl_sse4_2": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    "onednn_sse41": {"DNNL_MAX_CPU_ISA": "SSE41"},
    "glibc_no_avx2_fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
}
#: Short runs of each learner family and both physics-bearing tasks.
RUNS = {
    "bitflip_dqn": ["algo=dqn", "task=bitflip", "task.n_bits=4", "epochs=40"],
    "snake_ber": [
        "algo=ber",
        "task=fixed_target",
        "task.target=[0,0.1]",
        "task.max_steps=6",
        "epochs=8",
    ],
    "snake_sac": ["algo=sac", "task=random_target", "task.max_steps=4", "epochs=6"],
}


def train(run: list[str], run_dir: Path, env: dict[str, str], extra: list[str]) -> None:
    command = [sys.executable, "train.py", *run, *extra, "rerun.enabled=false", "threads=1"]
    command.append(f"hydra.run.dir={run_dir}")
    done = subprocess.run(
        command, cwd=ROOT, env={**os.environ, **env}, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise SystemExit(f"error: {' '.join(run)} under {env}: {done.stderr.strip()[-300:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, help="where the runs go (default: a temporary dir)")
    parser.add_argument("--mode", choices=("plain", "reproducible"), default="plain")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="cpu_dispatch_"))
    extra = ["reproducible=true"] if args.mode == "reproducible" else []
    print(f"cpu_dispatch: {args.mode} runs into {out}", flush=True)
    print(f"| run | {' | '.join(DISPATCH)} |\n|---|{'---|' * len(DISPATCH)}", flush=True)
    for name, run in RUNS.items():
        host = out / name / "host"
        train(run, host, {}, extra)
        cells = []
        for dispatch, env in DISPATCH.items():
            train(run, out / name / dispatch, env, extra)
            # the branch's own check of a replay: the wall clock aside, NaN equal to NaN
            difference = first_difference(host, out / name / dispatch, completed_epochs(host))
            where = None if difference is None else difference.split(":")[0]
            cells.append("same" if where is None else f"differs at {where}")
        print(f"| {name} | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
