"""`make mutation`: mutmut over the modules the suite must judge well, one module at a time.

Run ``python -m tests.mutation`` (all modules), ``python -m tests.mutation checker labels`` (some),
or ``python -m tests.mutation --report`` (only rewrite the report from the mutants/ folder of earlier
runs). Each module's mutants run against the fast tests in ``[tool.mutmut]`` of pyproject.toml that
reach the mutated function (mutmut records which tests call what). The kill rate per module goes to
data/bench/mutation.json; survivors listed in tests/mutation_equivalent.json with a reason are
equivalent mutants (no test can tell them apart) and count separately. docs/development.md says
how to read the report.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MUTANTS = REPO / "mutants"
REPORT = REPO / "data" / "bench" / "mutation.json"
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.json")
# name -> source file; mutant names are the dotted module path plus the function.
MODULES = {
    "checker": "capreq/allocate/_check.py",
    "labels": "capreq/trials/_labels.py",
    "reduce": "capreq/learn/_reduce.py",
    "execute": "capreq/experiment/_execute.py",
    "stages": "capreq/pipeline/_stages.py",
    "digests": "capreq/pipeline/_digests.py",
}
KILLED = {1, 3, 36, -24, 24, 152, 255}  # a failing test, a pytest error or a timeout kills a mutant
SURVIVED = {0}


def run_module(source: str, children: int) -> int:
    """Run mutmut on one source file's mutants; its exit status."""
    pattern = source.removesuffix(".py").replace("/", ".") + ".*"
    env = {**os.environ, "DO_NOT_TRACK": "1", "RERUN_ANALYTICS": "0", "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)  # mutmut puts mutants/ first; the source tree must not shadow it
    command = [sys.executable, "-m", "mutmut", "run", "--max-children", str(children), pattern]
    return subprocess.run(command, cwd=REPO, env=env, check=False).returncode


def module_report(source: str, equivalent: dict[str, str]) -> dict:
    """Counts, kill rate and survivors of one module from mutmut's record beside its mutated copy."""
    meta = MUTANTS / f"{source}.meta"
    if not meta.exists():
        return {"source": source, "mutants": 0, "note": "not run"}
    codes = json.loads(meta.read_text())["exit_code_by_key"]
    killed = sorted(name for name, code in codes.items() if code in KILLED)
    survived = sorted(name for name, code in codes.items() if code in SURVIVED)
    explained = [name for name in survived if name in equivalent]
    other = sorted(set(codes) - set(killed) - set(survived))  # no tests, not checked, segfault
    judged = len(killed) + len(survived)
    return {
        "source": source,
        "mutants": len(codes),
        "killed": len(killed),
        "survived": len(survived),
        "equivalent": len(explained),
        "unjudged": len(other),
        "kill_rate": round(len(killed) / judged, 4) if judged else None,
        "kill_rate_without_equivalent": (
            round(len(killed) / (judged - len(explained)), 4) if judged > len(explained) else None
        ),
        "unexplained_survivors": [name for name in survived if name not in equivalent],
    }


def write_report() -> dict:
    """data/bench/mutation.json from the mutants/ folder; returns what it wrote."""
    equivalent = json.loads(EQUIVALENT.read_text()) if EQUIVALENT.exists() else {}
    result = {
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
        "tool": "mutmut " + _mutmut_version(),
        "modules": {name: module_report(source, equivalent) for name, source in MODULES.items()},
    }
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(result, indent=2) + "\n")
    return result


def _mutmut_version() -> str:
    from importlib.metadata import version

    return version("mutmut")


def main(argv: list[str] | None = None) -> int:
    """Run the named modules (default all), then write and print the report."""
    parser = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"some of {', '.join(MODULES)} (default: all)")
    parser.add_argument("--report", action="store_true", help="only rewrite the report from mutants/")
    parser.add_argument("--children", type=int, default=2, help="mutants tested at once (default 2)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.modules) - set(MODULES))
    if unknown:
        parser.error(f"unknown module(s) {', '.join(unknown)}; known: {', '.join(MODULES)}")
    if not args.report:
        for name in args.modules or MODULES:
            print(f"== {name}: {MODULES[name]}", flush=True)
            run_module(MODULES[name], args.children)
    result = write_report()
    print(f"{'module':10} {'mutants':>8} {'killed':>7} {'survived':>9} {'equiv.':>7} {'kill rate':>10}")
    for name, row in result["modules"].items():
        rate = row.get("kill_rate")
        shown = "-" if rate is None else f"{100 * rate:.1f} %"
        print(
            f"{name:10} {row['mutants']:>8} {row.get('killed', 0):>7} {row.get('survived', 0):>9} "
            f"{row.get('equivalent', 0):>7} {shown:>10}"
        )
    print(f"wrote {REPORT.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
