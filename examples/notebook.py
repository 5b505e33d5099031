#!/usr/bin/python3
"""The pkmx Python API from an installed pkmx (`cmake --install`, or the .deb): no PYTHONPATH.

    python3 examples/notebook.py [OUT_DIR]

Cells (# %%) run as a script or in Jupyter/VS Code: load the paper's job from the installed
share/pkmx/jobs, evaluate one design along a line of poses, run a small explore and read its
summary, and draw the torques when matplotlib is there. Writes into OUT_DIR (default: a
temporary folder)."""
# %%
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

import pkmx  # from the prefix's dist-packages, found by python3 itself

print("pkmx", pkmx.__version__, "from", Path(pkmx.__file__).parent)

# The installed jobs: <prefix>/share/pkmx/jobs, the prefix being three levels above the package
# (lib/python3*/dist-packages/pkmx).
prefix = Path(pkmx.__file__).resolve().parents[4]
jobs = prefix / "share" / "pkmx" / "jobs"
out_dir = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="pkmx-notebook-"))
out_dir.mkdir(parents=True, exist_ok=True)

# %% One design of the paper's job, along a line of 1000 poses
job = pkmx.load_job(jobs / "cobem2013.toml")
print("studies:", job.studies)
d = job.design(offsets=(0.3, -0.5, 0.0))
x = np.linspace(-0.2, 0.2, 1000)
p = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
ev = pkmx.evaluate(d, p, pdot=(0.1, 0, 0), pddot=(1.0, 0, 0), mode="-++")
print(f"all reachable: {bool(ev['reachable'].all())}; peak |tau| = {np.nanmax(np.abs(ev['tau'])):.4f} N m; "
      f"min Type II margin = {np.nanmin(ev['type2_margin']):.4f}")

# %% A small explore: the paper's job with its 3RRR study only (one design point, 8 modes)
small = out_dir / "one-study.toml"
text = (jobs / "cobem2013.toml").read_text(encoding="utf-8")
head, _, _ = text.partition("[[study]]")
small.write_text(head + '[[study]]\nname = "3RRR"\nactive = []\n', encoding="utf-8")
result = pkmx.explore(small, out_dir / "one-study.h5", threads=None)
for row in pkmx.summary(result):
    print(f"{row['study']}: mode {row['mode']}, peak torque {row['max_torque']} N m, "
          f"{row['feasible_count']}/{row['total_count']} feasible")

# %% The torques along the line (skipped without matplotlib)
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    plt = None
if plt is not None and os.environ.get("PKMX_NOTEBOOK_PLOT", "1") == "1":
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for i in range(3):
        ax.plot(x, ev["tau"][:, i], label=f"motor {i + 1}")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("tau (N m)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "torques.png", dpi=100)
    print("wrote", out_dir / "torques.png")
