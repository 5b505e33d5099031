#!/usr/bin/python3
"""pkmx installed like a tool and a library (issue #23): `cmake --install` into a temporary prefix,
then, from a folder outside the source tree and with only the prefix on the paths: pkmx --version,
a small explore, pkmx-report, import pkmx, examples/notebook.py, examples/feedforward built against
the prefix (its torques equal pkmx inspect's), pkg-config, the man page and the bash completion;
no path of the source or build folder anywhere in the installed tree; the prefix moved still works.

    tests/install/test_install.py BUILD_DIR SOURCE_DIR VERSION
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

BUILD = SOURCE = VERSION = None
TMP = PREFIX = WORK = None
CMAKE = shutil.which("cmake") or "cmake"


def run(*args, env=None, cwd=None, check=True, timeout=300):
    r = subprocess.run([str(a) for a in args], cwd=cwd or WORK, env=env or clean_env(), capture_output=True,
                       text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, args))}: exit {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r


def python_dir(prefix):
    dirs = sorted(Path(prefix).glob("lib/python3*/dist-packages"))
    assert len(dirs) == 1, f"one Python folder expected under {prefix}/lib, got {dirs}"
    return dirs[0]


def normalised(flags):
    """-I and -L flags with their paths normalised (pkmx.pc's prefix is ${pcfiledir}/../..)."""
    return [f[:2] + os.path.normpath(f[2:]) if f[:2] in ("-I", "-L") else f for f in flags]


def clean_env(prefix=None, python=False):
    """PATH = the prefix's bin and the system's; PYTHONPATH only for python=True, and then only the
    prefix's package folder (where python3 itself looks for /usr and /usr/local)."""
    prefix = Path(prefix or PREFIX)
    env = {"PATH": f"{prefix / 'bin'}:/usr/bin:/bin", "HOME": str(TMP), "LC_ALL": "C.UTF-8",
           "MPLBACKEND": "Agg", "MPLCONFIGDIR": str(TMP / "mpl")}
    if python:
        env["PYTHONPATH"] = str(python_dir(prefix))
    return env


def setUpModule():
    global TMP, PREFIX, WORK
    TMP = Path(tempfile.mkdtemp(prefix="pkmx-install-test-"))
    PREFIX = TMP / "prefix"
    WORK = TMP / "work"
    WORK.mkdir()
    r = subprocess.run([CMAKE, "--install", str(BUILD), "--prefix", str(PREFIX)], capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"cmake --install failed:\n{r.stdout}\n{r.stderr}")
    for name in ("small_job.toml", "small_path.csv"):
        shutil.copy(SOURCE / "tests" / "export" / name, WORK / name)


def tearDownModule():
    shutil.rmtree(TMP, ignore_errors=True)


class Installed(unittest.TestCase):
    """In test order: the later tests use the earlier ones' files (explore -> report, export)."""

    def test_01_layout(self):
        for rel in ("bin/pkmx", "bin/pkmx-report", "include/pkmx/core/model.hpp", "include/pkmx/core/realtime.hpp",
                    "include/pkmx/core/kinematics.hxx", "include/pkmx/storage/h5.hpp",
                    "include/pkmx/geometry/workspace.hpp", "include/pkmx/version.hpp",
                    "lib/cmake/pkmx/pkmxConfig.cmake", "lib/cmake/pkmx/pkmxConfigVersion.cmake",
                    "lib/cmake/pkmx/pkmxTargets.cmake", "lib/pkgconfig/pkmx.pc", "lib/libpkmx_core.a",
                    "share/pkmx/jobs/cobem2013.toml", "share/pkmx/pkmxplot/report.py",
                    "share/man/man1/pkmx.1", "share/bash-completion/completions/pkmx",
                    "share/doc/pkmx/examples/feedforward/CMakeLists.txt"):
            self.assertTrue((PREFIX / rel).is_file(), rel)
        self.assertTrue(os.access(PREFIX / "bin" / "pkmx-report", os.X_OK))
        self.assertIn(f'"{VERSION}"', (PREFIX / "include/pkmx/version.hpp").read_text())
        targets = (PREFIX / "lib/cmake/pkmx/pkmxTargets.cmake").read_text()
        for layer in ("core", "job", "engine", "geometry", "storage", "optimise"):
            self.assertIn(f"add_library(pkmx::{layer} STATIC IMPORTED)", targets)
        files = [p for p in PREFIX.rglob("*") if p.is_file()]
        print(f"\ninstalled files: {len(files)}", file=sys.stderr)

    def test_01_headers_self_contained(self):
        """Every quoted include of an installed header resolves inside the installed headers."""
        include = PREFIX / "include"
        for header in (include / "pkmx").rglob("*.h*"):
            for name in re.findall(r'^#include "([^"]+)"', header.read_text(), re.M):
                self.assertTrue((include / "pkmx" / name).is_file() or (include / name).is_file(),
                                f"{header.relative_to(PREFIX)} includes {name}, which is not installed")

    def test_02_no_build_or_source_paths(self):
        needles = {str(BUILD.resolve()).encode(), str(SOURCE.resolve()).encode()}
        for p in PREFIX.rglob("*"):
            if p.is_file():
                data = p.read_bytes()
                for n in needles:
                    self.assertNotIn(n, data, f"{p} holds {n.decode()}")

    def test_03_version(self):
        r = run("pkmx", "--version")
        self.assertTrue(r.stdout.startswith(f"pkmx {VERSION} "), r.stdout)
        self.assertEqual(shutil.which("pkmx", path=clean_env()["PATH"]), str(PREFIX / "bin" / "pkmx"))

    def test_04_explore_summary_report(self):
        run("pkmx", "explore", "small_job.toml", "-o", "out.h5", "--quiet")
        summary = json.loads(run("pkmx", "summary", "out.h5", "--json").stdout)
        self.assertEqual([s["study"] for s in summary], ["axis1", "recorded"])
        r = run("pkmx-report", "out.h5", "-o", "report", "-q", "-j", "2", timeout=600)
        self.assertTrue((WORK / "report" / "index.html").is_file(), r.stdout + r.stderr)
        self.assertIn("usage: pkmx-report", run("pkmx-report", "--help").stdout)

    def test_05_python(self):
        code = ("import json, pkmx, sys; "
                "assert pkmx.__file__.startswith(sys.argv[1]), pkmx.__file__; "
                "print(json.dumps({'version': pkmx.__version__, 'summary': pkmx.summary('out.h5')}))")
        r = run("python3", "-c", code, str(PREFIX), env=clean_env(python=True))
        got = json.loads(r.stdout)
        self.assertEqual(got["version"], VERSION)
        self.assertEqual(got["summary"], json.loads(run("pkmx", "summary", "out.h5", "--json").stdout))
        r = run("python3", PREFIX / "share/doc/pkmx/examples/notebook.py", WORK / "notebook",
                env=dict(clean_env(python=True), PKMX_NOTEBOOK_PLOT="0"))
        self.assertIn("3RRR: mode", r.stdout)

    def test_06_feedforward_equals_inspect(self):
        run("pkmx", "export", "out.h5", "--best", "axis1", "-o", "machine")
        cfg = json.loads((WORK / "machine" / "machine.json").read_text())
        src = WORK / "feedforward-src"
        shutil.copytree(PREFIX / "share/doc/pkmx/examples/feedforward", src)
        gen = ["-G", "Ninja"] if shutil.which("ninja") else []
        run(CMAKE, "-S", src, "-B", WORK / "ff", f"-DCMAKE_PREFIX_PATH={PREFIX}", *gen, timeout=600)
        run(CMAKE, "--build", WORK / "ff", timeout=600)
        samples = [0, 57, 100, 200]
        args = [x for k in samples for x in ("--print-sample", k)]
        r = run(WORK / "ff" / "feedforward", "machine", "--no-wait", "--repeat", "20", *args)
        rows = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
        self.assertEqual([row["sample"] for row in rows], samples)
        self.assertIn("max |tau - trajectory.csv tau| = 0 N m", r.stdout)
        offsets = ",".join(repr(leg["offset"]) for leg in cfg["design"]["legs"])
        for row in rows:
            self.assertEqual(row["status"], "ok")
            fmt = lambda v: ",".join(repr(x) for x in v)  # noqa: E731
            inspect = json.loads(run("pkmx", "inspect", "small_job.toml", f"--pose={fmt(row['pose'])}",
                                     f"--vel={fmt(row['vel'])}", f"--acc={fmt(row['acc'])}", f"--offsets={offsets}",
                                     f"--mode={cfg['working_mode']['name']}", "--json").stdout)
            self.assertEqual(inspect["tau"], row["tau"], row["sample"])      # exactly: the same bits
            self.assertEqual(inspect["force"], row["force"], row["sample"])
            self.assertEqual(inspect["theta"], row["theta"], row["sample"])
        # The 1 kHz loop itself, briefly, and its latency line.
        r = run(WORK / "ff" / "feedforward", "machine")
        self.assertRegex(r.stdout, r"latency per call: median \d+ ns, 99\.9% \d+ ns, max \d+ ns")
        print("\n" + r.stdout.strip(), file=sys.stderr)
        # A bad folder: exit 2, the file named.
        r = run(WORK / "ff" / "feedforward", "no-such-export", check=False)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("no-such-export/machine.json", r.stderr)

    def test_06_every_target(self):
        """find_package(pkmx) without components: every layer's target, linked into one program."""
        proj = WORK / "all-targets"
        proj.mkdir()
        layers = ["core", "job", "engine", "geometry", "storage", "results", "optimise", "optimise_results"]
        (proj / "CMakeLists.txt").write_text(
            "cmake_minimum_required(VERSION 3.22)\nproject(all_targets LANGUAGES C CXX)\n"
            "set(CMAKE_CXX_STANDARD 20)\nfind_package(pkmx 0.1 REQUIRED)\n"
            "add_executable(all_targets main.cpp)\n"
            f"target_link_libraries(all_targets PRIVATE {' '.join('pkmx::' + l for l in layers)})\n")
        (proj / "main.cpp").write_text(
            '#include "core/model.hpp"\n#include "storage/h5.hpp"\n#include <pkmx/version.hpp>\n#include <cstdio>\n'
            "int main() {\n  std::printf(\"%s %g\\n\", pkmx::kVersion, pkmx::platform_circumradius(pkmx::Design{}));\n}\n")
        gen = ["-G", "Ninja"] if shutil.which("ninja") else []
        run(CMAKE, "-S", proj, "-B", proj / "build", f"-DCMAKE_PREFIX_PATH={PREFIX}", "-DCMAKE_BUILD_TYPE=Release",
            *gen, timeout=600)
        run(CMAKE, "--build", proj / "build", timeout=600)
        self.assertEqual(run(proj / "build" / "all_targets").stdout.split()[0], VERSION)
        # A version the package does not accept.
        (proj / "CMakeLists.txt").write_text((proj / "CMakeLists.txt").read_text().replace(
            "find_package(pkmx 0.1 REQUIRED)", "find_package(pkmx 1.0 REQUIRED)"))
        r = run(CMAKE, "-S", proj, "-B", proj / "build-v1", f"-DCMAKE_PREFIX_PATH={PREFIX}", *gen, check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("not accepted", r.stderr)
        self.assertIn(f"version: {VERSION}", r.stderr)

    def test_07_pkg_config(self):
        env = dict(clean_env(), PKG_CONFIG_PATH=str(PREFIX / "lib/pkgconfig"))
        flags = run("pkg-config", "--cflags", "--libs", "pkmx", env=env).stdout.split()
        self.assertIn(f"-I{PREFIX}/include/pkmx", normalised(flags))
        self.assertIn("-lpkmx_core", flags)
        self.assertEqual(run("pkg-config", "--modversion", "pkmx", env=env).stdout.strip(), VERSION)
        # A controller without CMake: one pose through the real-time API, linked by pkg-config alone.
        (WORK / "rt.cpp").write_text(
            '#include "core/realtime.hpp"\n#include <pkmx/version.hpp>\n#include <cstdio>\n'
            "int main() {\n  pkmx::Design d;\n  const pkmx::Vec2 base[3] = {{0.0, 1.33}, {1.15, -0.67}, {-1.15, -0.67}};\n"
            "  for (int i = 0; i < 3; ++i) {\n    d.legs[i].base0 = base[i];\n"
            "    d.legs[i].platform_joint = 0.2 * pkmx::unit_at(1.5707963267948966 + 2.0943951023931953 * i);\n"
            "    d.legs[i].crank.mass = d.legs[i].coupler.mass = 0.4;\n  }\n"
            "  d.platform = {0.4, 0.008};\n  d.characteristic_length = 0.2;\n"
            "  pkmx::rt::PreparedDesign prepared;\n"
            "  if (pkmx::rt::prepare(d, pkmx::WorkingMode{5}, prepared) != pkmx::rt::Status::ok) return 1;\n"
            "  const auto r = pkmx::rt::inverse_dynamics(prepared, {0.05, 0.0, 0.1}, {0.1, 0, 0}, {1, 0, 0});\n"
            '  std::printf("%s %s %.17g\\n", pkmx::kVersion, pkmx::rt::to_string(r.status), r.tau.x());\n'
            "  return r.ok() ? 0 : 1;\n}\n")
        run("c++", "-std=c++20", "-O1", "rt.cpp", "-o", "rt", *flags, env=env, timeout=600)
        out = run(WORK / "rt").stdout.split()
        self.assertEqual(out[:2], [VERSION, "ok"])

    def test_08_man_page_and_completion(self):
        man = (PREFIX / "share/man/man1/pkmx.1").read_text()
        self.assertTrue(man.startswith(".\\\"") or man.startswith(".TH"), man[:80])
        self.assertIn(".TH PKMX", man)
        completion = (PREFIX / "share/bash-completion/completions/pkmx").read_text()
        top = run("pkmx", "--help").stdout
        subcommands = re.findall(r"^  ([a-z]+) ", top.split("Subcommands:")[1], re.M)
        self.assertGreaterEqual(len(subcommands), 7)
        for sub in subcommands:
            self.assertIn(f".SS {sub}", man)
            self.assertIn(f"{sub})", completion)
            for opt in re.findall(r"^  (?:-\w,)?(--[a-z-]+)", run("pkmx", sub, "--help").stdout, re.M):
                if opt != "--help":
                    self.assertRegex(completion, rf"{sub}\) opts=\"[^\"]*{re.escape(opt)}\b", f"{sub} {opt}")
        r = run("bash", "-c", f"source {PREFIX}/share/bash-completion/completions/pkmx; "
                "COMP_WORDS=(pkmx exp); COMP_CWORD=1; _pkmx; echo ${COMPREPLY[@]}")
        self.assertEqual(r.stdout.split(), ["explore", "export"])

    def test_09_moved_prefix(self):
        global PREFIX
        moved = TMP / "elsewhere" / "pkmx"
        moved.parent.mkdir()
        shutil.move(PREFIX, moved)
        PREFIX = moved
        self.assertTrue(run("pkmx", "--version").stdout.startswith(f"pkmx {VERSION}"))
        run("python3", "-c", "import pkmx, sys; assert pkmx.__file__.startswith(sys.argv[1])", str(moved),
            env=clean_env(python=True))
        self.assertIn("usage: pkmx-report", run("pkmx-report", "--help").stdout)
        run("pkmx-report", "out.h5", "-o", "report-moved", "-q", "-j", "2", timeout=600)
        env = dict(clean_env(), PKG_CONFIG_PATH=str(moved / "lib/pkgconfig"))
        self.assertIn(f"-I{moved}/include/pkmx", normalised(run("pkg-config", "--cflags", "pkmx", env=env).stdout.split()))
        # The CMake package from its new place (configure only: finding it is what can break).
        gen = ["-G", "Ninja"] if shutil.which("ninja") else []
        r = run(CMAKE, "-S", WORK / "feedforward-src", "-B", WORK / "ff-moved", f"-DCMAKE_PREFIX_PATH={moved}", *gen)
        cache = (WORK / "ff-moved" / "CMakeCache.txt").read_text()
        self.assertIn(f"pkmx_DIR:PATH={moved}/lib/cmake/pkmx", cache, r.stdout)


if __name__ == "__main__":
    BUILD, SOURCE, VERSION = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve(), sys.argv[3]
    unittest.main(argv=sys.argv[:1], verbosity=2)
