"""Scaffolding shared by the end-to-end tests of pkmx optimise (test_optimise.py, test_online.py):
one optimise run per test class, and whole-file comparison of HDF5 outputs."""
import os
import subprocess
import tempfile

import h5py
import numpy as np


def run(pkmx, *args, **kw):
    return subprocess.run([pkmx, *map(str, args)], capture_output=True, text=True, **kw)


def datasets(path, prefix=""):
    """Every dataset and attribute of a file (under prefix; the root's attributes only without one),
    as {path: bytes}."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if not name.startswith(prefix):
                return
            for k, v in obj.attrs.items():
                out[name + "@" + k] = np.asarray(v).tobytes()
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()].tobytes() if obj.size else b""
        if not prefix:
            for k, v in f.attrs.items():
                out["/@" + k] = np.asarray(v).tobytes()
        f.visititems(visit)
    return out


def optimise_once(cls, pkmx, job):
    """setUpClass of a test class: `pkmx optimise JOB --threads 1` into cls.one (stderr: cls.stderr)."""
    cls.tmp = tempfile.TemporaryDirectory()
    cls.one = os.path.join(cls.tmp.name, "one.h5")
    r = run(pkmx, "optimise", job, "-o", cls.one, "--threads", "1")
    assert r.returncode == 0, r.stderr
    cls.stderr = r.stderr


def assert_same_contents(test, a_path, b_path, prefix=""):
    """Byte-identical datasets and attributes (under prefix) in two files; returns their keys."""
    a, b = datasets(a_path, prefix), datasets(b_path, prefix)
    test.assertEqual(sorted(a), sorted(b))
    for k in a:
        test.assertEqual(a[k], b[k], k)
    return a
