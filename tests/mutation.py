"""`make mutation`: mutmut over the modules the suite must judge well, one module at a time.

Run ``python -m tests.mutation`` (all modules), ``python -m tests.mutation checker labels`` (some),
``python -m tests.mutation --report`` (only re-summarise data/bench/mutation.json) or
``python -m tests.mutation --log FILE reduce`` (read the verdicts from a saved mutmut output).
Each module's mutants run against the fast tests in ``[tool.mutmut]`` of pyproject.toml that reach
the mutated function (mutmut records which tests call what). The kill rate per module goes to
data/bench/mutation.json; survivors listed in tests/mutation_equivalent.json with a reason are
equivalent mutants (no test can tell them apart) and count separately. docs/development.md says
how to read the report.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MUTANTS = REPO / "mutants"
REPORT = REPO / "data" / "bench" / "mutation.json"
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.json")
# name -> source file or package folder; mutant names are the dotted module path plus the function.
# Every module that decides a result: what the labels, the learner, the plan and the caches say.
MODULES = {
    "checker": "capreq/allocate/_plans/_check.py",
    "decode": "capreq/allocate/_plans/_decode.py",
    "policy": "capreq/allocate/_policy.py",
    "teams": "capreq/allocate/_teams.py",
    "bounds": "capreq/allocate/_bounds",
    "labels": "capreq/trials/_labels.py",
    "rules": "capreq/trials/_rules.py",
    "sequential": "capreq/trials/_sequential.py",
    "import": "capreq/trials/_import.py",
    "learner": "capreq/learn/_learner.py",
    "reduce": "capreq/learn/_reduce.py",
    "negatives": "capreq/learn/negatives",
    "pattern": "capreq/learn/_pattern.py",
    "pattern_search": "capreq/learn/_pattern_search.py",
    "active": "capreq/learn/_active.py",
    "bootstrap": "capreq/learn/_bootstrap.py",
    "execute": "capreq/experiment/_execute.py",
    "stages": "capreq/pipeline/_stages.py",
    "digests": "capreq/pipeline/_digests.py",
    "plan": "capreq/pipeline/_plan.py",
    "export": "capreq/export",
    "sweep": "capreq/sim/_sweep.py",
    "rounds": "capreq/sim/_rounds.py",  # the sweep's resume: which stored trials it reuses
    "seeds": "capreq/sim/_worker.py",  # trial_seed and the per-trial run
}
# mutmut's last lines list each mutant it ran with an emoji for its verdict.
VERDICTS = {"🎉": "killed", "⏰": "timeout", "🙁": "survived", "🫥": "no tests", "🤔": "suspicious"}
# mutmut's exit codes in mutants/<file>.meta (mutmut.stats.status_by_exit_code); a crash or a kill
# at the CPU-time limit is the tests noticing, as a timeout is.
EXIT_CODES = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped"}
EXIT_CODES |= {36: "timeout", -24: "timeout", 24: "timeout", 152: "timeout", 255: "timeout", -11: "timeout"}
EXIT_CODES |= {-9: "timeout", 37: "caught by type check", None: "not checked"}
RESULT_LINE = re.compile(r"^(\S+) (capreq\.\S+__mutmut_\d+)$")


def run_module(source: str, children: int, names: list[str] | None = None) -> dict[str, str]:
    """Run mutmut on one source's mutants (or only `names`), echoing its output; mutant name -> verdict."""
    env = {**os.environ, "DO_NOT_TRACK": "1", "RERUN_ANALYTICS": "0", "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)  # mutmut puts mutants/ first; the source tree must not shadow it
    command = [
        sys.executable,
        "-m",
        "mutmut",
        "run",
        "--max-children",
        str(children),
        *(names or [pattern_of(source)]),
    ]
    done = subprocess.run(command, cwd=REPO, env=env, check=False, capture_output=True, text=True)
    sys.stdout.write(done.stdout[-2000:])
    return verdicts(done.stdout, source)


def pattern_of(source: str) -> str:
    """The mutant-name pattern of a source file or package folder (its dotted module path)."""
    return source.removesuffix(".py").rstrip("/").replace("/", ".") + ".*"


def verdicts(output: str, source: str) -> dict[str, str]:
    """The verdicts mutmut printed for the mutants of one source file."""
    prefix = pattern_of(source)[:-1]
    found = {}
    for line in output.replace("\r", "\n").splitlines():
        match = RESULT_LINE.match(line.strip())
        if match and match.group(2).startswith(prefix):
            found[match.group(2)] = VERDICTS.get(match.group(1), "other")
    return found


def meta_verdicts(source: str) -> dict[str, str]:
    """The verdicts mutmut stored in mutants/ for one source file or folder (also of a stopped run)."""
    path = MUTANTS / source
    metas = sorted(path.rglob("*.py.meta")) if path.is_dir() else [path.with_name(path.name + ".meta")]
    found = {}
    for meta in metas:
        if meta.exists():
            for name, code in json.loads(meta.read_text())["exit_code_by_key"].items():
                found[name] = EXIT_CODES.get(code, "suspicious")
    return found


def module_report(source: str, results: dict[str, str], equivalent: dict[str, str]) -> dict:
    """Counts, kill rate and survivors of one module."""
    count = {v: sum(1 for r in results.values() if r == v) for v in ("killed", "timeout", "survived")}
    survived = sorted(name for name, verdict in results.items() if verdict == "survived")
    explained = [name for name in survived if name in equivalent]
    killed = count["killed"] + count["timeout"]  # a mutant that makes the tests hang is caught too
    judged = killed + count["survived"]
    return {
        "source": source,
        "mutants": len(results),
        **count,
        "unjudged": len(results) - judged,
        "kill_rate": round(killed / judged, 4) if judged else None,
        "equivalent": len(explained),
        "kill_rate_without_equivalent": (
            round(killed / (judged - len(explained)), 4) if judged > len(explained) else None
        ),
        "unexplained_survivors": [name for name in survived if name not in equivalent],
        "verdicts": dict(sorted(results.items())),
    }


def write_report(new: dict[str, dict[str, str]]) -> dict:
    """Merge the new verdicts (module -> mutant -> verdict) into data/bench/mutation.json."""
    equivalent = json.loads(EQUIVALENT.read_text()) if EQUIVALENT.exists() else {}
    old = json.loads(REPORT.read_text())["modules"] if REPORT.exists() else {}
    modules = {}
    for name, source in MODULES.items():
        results = new.get(name) or old.get(name, {}).get("verdicts", {})
        modules[name] = module_report(source, results, equivalent)
        if name in new:
            modules[name]["date"] = datetime.now(UTC).strftime("%Y-%m-%d")
        elif name in old and "date" in old[name]:
            modules[name]["date"] = old[name]["date"]
    result = {"tool": "mutmut " + _mutmut_version(), "modules": modules}
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(result, indent=2, ensure_ascii=False) + "\n")
    return result


def markdown_table(modules: dict[str, dict]) -> str:
    """The per-module table of docs/development.md: measured modules with their date, the rest pending."""
    lines = [
        "| module | file | date | mutants | not run | killed | survived | equiv. | kill rate w/o equiv. |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, row in modules.items():
        if "date" not in row:
            lines.append(f"| {name} | `{row['source']}` | pending | | | | | | |")
            continue
        rate = row["kill_rate_without_equivalent"]
        shown = "-" if rate is None else f"{100 * rate:.1f} %"
        lines.append(
            f"| {name} | `{row['source']}` | {row['date']} | {row['mutants']} | {row['unjudged']} | "
            f"{row['killed'] + row['timeout']} | {row['survived']} | {row['equivalent']} | {shown} |"
        )
    return "\n".join(lines)


def _mutmut_version() -> str:
    from importlib.metadata import version

    return version("mutmut")


def main(argv: list[str] | None = None) -> int:
    """Run the named modules (default all), then merge their verdicts into the report and print it."""
    parser = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help=f"some of {', '.join(MODULES)} (default: all)")
    parser.add_argument("--report", action="store_true", help="only rewrite the report from mutation.json")
    parser.add_argument("--log", type=Path, help="read the verdicts from a saved mutmut output instead")
    parser.add_argument(
        "--from-mutants",
        action="store_true",
        help="read the verdicts mutmut stored in mutants/ (a stopped run's too) instead of running",
    )
    parser.add_argument("--children", type=int, default=2, help="mutants tested at once (default 2)")
    parser.add_argument(
        "--markdown", action="store_true", help="print the report as docs/development.md's table"
    )
    parser.add_argument(
        "--list", action="store_true", help="print the modules and their sources, run nothing"
    )
    parser.add_argument(
        "--survivors",
        action="store_true",
        help="re-judge only each module's unexplained survivors in the report (after writing their tests)",
    )
    args = parser.parse_args(argv)
    unknown = sorted(set(args.modules) - set(MODULES))
    if unknown:
        parser.error(f"unknown module(s) {', '.join(unknown)}; known: {', '.join(MODULES)}")
    if args.markdown:
        print(markdown_table(json.loads(REPORT.read_text())["modules"]))
        return 0
    if args.list:
        for name, source in MODULES.items():
            print(f"{name:15} {source}")
        return 0
    new: dict[str, dict[str, str]] = {}
    old = json.loads(REPORT.read_text())["modules"] if REPORT.exists() else {}
    for name in args.modules or MODULES:
        if args.log:
            new[name] = verdicts(args.log.read_text(), MODULES[name])
        elif args.from_mutants:
            found = meta_verdicts(MODULES[name])
            if any(v in ("killed", "timeout", "survived") for v in found.values()):
                new[name] = found
        elif args.survivors:
            before = old.get(name, {})
            if before.get("unexplained_survivors"):
                print(f"== {name}: {len(before['unexplained_survivors'])} survivors", flush=True)
                again = run_module(MODULES[name], args.children, before["unexplained_survivors"])
                new[name] = {**before["verdicts"], **again}
        elif not args.report:
            print(f"== {name}: {MODULES[name]}", flush=True)
            new[name] = run_module(MODULES[name], args.children)
    result = write_report({name: found for name, found in new.items() if found})
    print(
        f"{'module':15} {'date':10} {'mutants':>8} {'killed':>7} {'survived':>9} {'equiv.':>7} "
        f"{'kill rate':>10} {'w/o equiv.':>11}"
    )
    for name, row in result["modules"].items():
        rates = [row.get("kill_rate"), row.get("kill_rate_without_equivalent")]
        shown = ["-" if rate is None else f"{100 * rate:.1f} %" for rate in rates]
        killed = row["killed"] + row["timeout"]
        print(
            f"{name:15} {row.get('date', 'pending'):10} {row['mutants']:>8} {killed:>7} "
            f"{row['survived']:>9} {row['equivalent']:>7} {shown[0]:>10} {shown[1]:>11}"
        )
    print(f"wrote {REPORT.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
