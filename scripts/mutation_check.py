#!/usr/bin/env python3
"""`make mutation-check`: do the tests catch a wrong physics? Three deliberate faults, each applied alone to a
scratch copy of the working tree, with the tests that should catch it run there; the fault must make at
least one of them fail. The checkout itself is never touched.

    python3 scripts/mutation_check.py [--keep]      # (--keep: leave the scratch copies in /tmp for a look)

Prints one line per fault: the test(s) that failed, or "NOT CAUGHT"; exit status 1 if any fault survives.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# name: (file, text, replacement, tests that must catch it)
MUTATIONS = {
    "friction read as mus * 0.5": (
        "yade_scripts/contact_laws.py",
        "self.name, self.mus, self.mur, self.e, self.e_source = name, mus, mur, e, e_source",
        "self.name, self.mus, self.mur, self.e, self.e_source = name, mus * 0.5, mur, e, e_source",
        ["tests/test_contact_laws_yade.py::test_seed_slides_at_the_friction_angle"]),
    "image estimator's angle off by +1 deg": (
        "yade_scripts/repose_angle.py",
        "out['angle_deg'] = 0.5 * (out['angle_left_deg'] + out['angle_right_deg'])",
        "out['angle_deg'] = 0.5 * (out['angle_left_deg'] + out['angle_right_deg']) + 1.0",
        ["tests/test_repose_angle.py"]),
    "metering count doubled": (
        "yade_scripts/fluted_wheel.py",
        "'n_counted': int(len(events))",
        "'n_counted': int(2 * len(events))",
        ["tests/test_metering_yade.py"]),
}


def scratch_copy():
    """The working tree's tracked and new files (git ls-files), uncommitted edits included; .venv linked."""
    d = Path(tempfile.mkdtemp(prefix="mutation-"))
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split("\n")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            (d / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, d / f)
    os.symlink(ROOT / ".venv", d / ".venv")
    return d


def check(name, path, old, new, tests, keep):
    d = scratch_copy()
    try:
        f = d / path
        text = f.read_text()
        if text.count(old) != 1:
            return f"{name}: the text to mutate is not (once) in {path}: update scripts/mutation_check.py"
        f.write_text(text.replace(old, new))
        env = dict(os.environ, SEEDDEM_CATALOGUE=str(d / "catalogue.sqlite"))
        r = subprocess.run([str(d / ".venv" / "bin" / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider",
                            "-rf", *tests], cwd=d, env=env, capture_output=True, text=True)
        failed = [l.split(" ", 1)[1].split(" - ")[0] for l in r.stdout.splitlines() if l.startswith("FAILED ")]
        if r.returncode == 0:
            return f"{name}: NOT CAUGHT by {', '.join(tests)}"
        return f"{name}: caught by {len(failed)} test(s): {', '.join(failed) or r.stdout.strip().splitlines()[-1]}"
    finally:
        if not keep:
            shutil.rmtree(d, ignore_errors=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", action="store_true")
    a = ap.parse_args(argv)
    lines = [check(name, *spec, a.keep) for name, spec in MUTATIONS.items()]
    print("\n".join(lines))
    return 1 if any("NOT CAUGHT" in l or "update scripts" in l for l in lines) else 0


if __name__ == "__main__":
    sys.exit(main())
