"""pkmx: the planar 3RRR / (P)RRR model of the pkmx command line, for notebooks and scripts.

Every number comes from the same C++ libraries the ``pkmx`` executable links; this package only
converts. Arrays are float64, per-sample triples have shape (N, 3) ((3,) is one sample). See
docs/python.md for the API and the mapping of errors to exceptions.
"""
import json as _json
import os as _os

from ._pkmx import Design, Job, __version__, buildable, evaluate, inverse_kinematics, load_job
from . import _pkmx

__all__ = ["Design", "Job", "buildable", "evaluate", "explore", "inverse_kinematics", "load_job", "optimise", "summary",
           "__version__"]


def explore(job, out, threads=None, *, block=4096, deflate=1, resume=False):
    """Runs ``pkmx explore JOB -o OUT --quiet`` (the CLI's own code, the GIL released) and returns OUT.

    threads=None uses every core; the file does not depend on it. A bad job raises ValueError."""
    return _pkmx._explore(_os.fspath(job), _os.fspath(out), threads, block, deflate, resume)


def optimise(job, out, threads=None, seed=None, *, resume=False):
    """Runs ``pkmx optimise JOB -o OUT --quiet [--seed SEED] [--resume]`` (the CLI's own code, the
    GIL released) and returns the file written. threads=None uses every core; the file does not
    depend on it. resume=True continues from OUT.ckpt (docs/cluster.md)."""
    return _pkmx._optimise(_os.fspath(job), _os.fspath(out), threads, seed, resume)


def summary(path):
    """The best design of each study of an explore or optimise output: a list of dicts with the
    same keys and values as ``pkmx summary --json``."""
    path = _os.fspath(path)
    if not _os.path.isfile(path):
        raise FileNotFoundError(2, "No such file", path)
    return _json.loads(_pkmx._summary_json(path))
