#!/usr/bin/python3
"""The Debian package (issue #23): `cpack -G DEB` of the build, into a temporary folder, then
its control fields and file list (dpkg-deb -f / -c), no build or source path in its files, and
its contents unpacked (dpkg-deb -x, no root needed) run: pkmx --version, import pkmx.
Exit 77 (CTest: skipped) with a message when dpkg-deb or dpkg-shlibdeps is missing.

    tests/install/test_deb.py BUILD_DIR SOURCE_DIR VERSION
"""
import re
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

BUILD = SOURCE = VERSION = None
TMP = DEB = None


def run(*args, **kw):
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, args))}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def setUpModule():
    global TMP, DEB
    TMP = Path(tempfile.mkdtemp(prefix="pkmx-deb-test-"))
    cpack = Path(shutil.which("cmake")).with_name("cpack")
    run(cpack, "-G", "DEB", "--config", BUILD / "CPackConfig.cmake", "-B", TMP, cwd=BUILD)
    debs = list(TMP.glob("*.deb"))
    assert len(debs) == 1, debs
    DEB = debs[0]


def tearDownModule():
    shutil.rmtree(TMP, ignore_errors=True)


class Deb(unittest.TestCase):
    def test_name_and_control(self):
        arch = run("dpkg", "--print-architecture").strip()
        self.assertEqual(DEB.name, f"pkmx_{VERSION}_{arch}.deb")
        fields = dict(re.findall(r"^(\S+): (.*)$", run("dpkg-deb", "-f", DEB), re.M))
        self.assertEqual(fields["Package"], "pkmx")
        self.assertEqual(fields["Version"], VERSION)
        self.assertEqual(fields["Architecture"], arch)
        depends = [d.strip().split(" ")[0] for d in fields["Depends"].split(",")]
        # From dpkg-shlibdeps (the binaries' shared libraries) ...
        for lib in ("libc6", "libstdc++6", "libtbb12", "libtomlplusplus3", "libnlopt0"):
            self.assertIn(lib, depends)
        self.assertTrue(any(d.startswith("libhdf5") for d in depends), depends)
        # ... and the Python packages the module and pkmx-report import.
        for pkg in ("python3", "python3-numpy", "python3-h5py", "python3-matplotlib", "python3-pil"):
            self.assertIn(pkg, depends)
        size_kib = DEB.stat().st_size / 1024
        print(f"\n{DEB.name}: {size_kib:.0f} KiB\nDepends: {fields['Depends']}", file=sys.stderr)

    def test_files(self):
        listing = run("dpkg-deb", "-c", DEB)
        names = {line.split()[-1].lstrip(".") for line in listing.splitlines()}
        for path in ("/usr/bin/pkmx", "/usr/bin/pkmx-report", "/usr/include/pkmx/core/realtime.hpp",
                     "/usr/include/pkmx/version.hpp", "/usr/lib/cmake/pkmx/pkmxConfig.cmake",
                     "/usr/lib/pkgconfig/pkmx.pc", "/usr/lib/python3/dist-packages/pkmx/__init__.py",
                     "/usr/share/pkmx/jobs/cobem2013.toml", "/usr/share/pkmx/pkmxplot/report.py",
                     "/usr/share/man/man1/pkmx.1", "/usr/share/bash-completion/completions/pkmx"):
            self.assertIn(path, names)
        self.assertTrue(any(re.match(r"/usr/lib/python3/dist-packages/pkmx/_pkmx\..*\.so$", n) for n in names))
        self.assertFalse([n for n in names if n.startswith("/usr/local")])

    def test_unpacked(self):
        root = TMP / "root"
        run("dpkg-deb", "-x", DEB, root)
        needles = [str(BUILD.resolve()).encode(), str(SOURCE.resolve()).encode()]
        for p in root.rglob("*"):
            if p.is_file():
                data = p.read_bytes()
                for n in needles:
                    self.assertNotIn(n, data, f"{p} holds {n.decode()}")
        env = {"PATH": f"{root}/usr/bin:/usr/bin:/bin", "PYTHONPATH": f"{root}/usr/lib/python3/dist-packages"}
        self.assertTrue(run("pkmx", "--version", env=env, cwd=TMP).startswith(f"pkmx {VERSION}"))
        out = run("python3", "-c", "import pkmx; print(pkmx.__version__, pkmx.__file__)", env=env, cwd=TMP)
        self.assertTrue(out.startswith(f"{VERSION} {root}/usr/lib/python3/dist-packages/pkmx/"), out)


if __name__ == "__main__":
    BUILD, SOURCE, VERSION = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve(), sys.argv[3]
    missing = [tool for tool in ("dpkg-deb", "dpkg-shlibdeps", "dpkg") if not shutil.which(tool)]
    if missing:
        print(f"test_deb: skipped: {', '.join(missing)} not installed (Debian's dpkg-dev; scripts/setup)")
        sys.exit(77)
    unittest.main(argv=sys.argv[:1], verbosity=2)
