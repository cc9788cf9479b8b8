"""The README and docs/ stay true to the software: commands exist with the options shown, links resolve,
the README's Python example runs, and the front page stays a front page."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import typer.main
from typer.testing import CliRunner

from flows.app import app
from tests.helpers import REPO

README = REPO / "README.md"
PAGES = sorted((REPO / "docs").glob("*.md"))
CLI = typer.main.get_command(app)
HISTORY = re.compile(r"\bissue \d+|\bthis session\b|\bprevious version\b", re.IGNORECASE)


def command_lines(text: str) -> list[str]:
    """Every `capreq ...` invocation: inline code spans and lines of fenced shell blocks."""
    found = re.findall(r"`(capreq [^`]+)`", text)
    for block in re.findall(r"```(?:bash|sh|console)?\n(.*?)```", text, flags=re.DOTALL):
        for line in block.splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith("capreq "):
                found.append(line.split("  #")[0].rstrip(" \\"))
    return found


def resolve(line: str) -> tuple[Any, list[str], list[str]]:
    """The command an invocation names, the path to it, and the option words it uses."""
    words = shlex.split(line, comments=True)[1:]
    command, path = CLI, ["capreq"]
    # typer vendors click, so a group is whatever has subcommands
    while hasattr(command, "commands") and words and words[0] in command.commands:
        command = command.commands[words[0]]
        path.append(words.pop(0))
    options = [w.split("=")[0] for w in words if w.startswith("-")]
    return command, path, options


def command_map() -> list[str]:
    """The commands of the README's "I want to ..." table."""
    table = README.read_text().split("## I want to ...")[1].split("\n## ")[0]
    return [
        line
        for row in table.splitlines()
        if row.startswith("|")
        for line in re.findall(r"`(capreq [^`]+)`", row)
    ]


def test_the_readme_is_a_front_page_with_its_picture() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert pictures and all((REPO / p).is_file() for p in pictures)
    assert "make run" in text and "make test" in text


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_every_command_shown_exists_with_the_options_shown(page: Path) -> None:
    problems = []
    for line in command_lines(page.read_text()):
        command, path, options = resolve(line)
        if hasattr(command, "commands") and options != ["--help"]:
            problems.append(f"{line!r}: `{' '.join(path)}` needs a subcommand")
            continue
        known = {opt for param in command.params for opt in (*param.opts, *param.secondary_opts)}
        known.add("--help")
        problems += [f"{line!r}: {' '.join(path)} has no option {opt}" for opt in options if opt not in known]
    assert problems == []


def test_the_quick_rows_of_the_command_map_answer_help() -> None:
    rows = command_map()
    assert len(rows) >= 10
    runner = CliRunner()
    for path in dict.fromkeys(" ".join(resolve(line)[1][1:]) for line in rows):
        result = runner.invoke(app, [*path.split(), "--help"])
        assert result.exit_code == 0, f"capreq {path} --help: {result.output}"
        assert "Usage" in result.output


def test_the_console_script_answers_help() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "flows.cli", "--help"], capture_output=True, text=True, timeout=120, cwd=REPO
    )
    assert done.returncode == 0, done.stderr
    assert "run" in done.stdout and "allocate" in done.stdout


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_relative_links_resolve(page: Path) -> None:
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text())
    broken = [link for link in links if "://" not in link and not (page.parent / link).exists()]
    assert broken == []


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_pages_describe_the_software_not_its_history(page: Path) -> None:
    assert HISTORY.findall(page.read_text()) == []


def test_the_readme_python_example_runs_and_prints_what_it_says() -> None:
    code = README.read_text().split("```python\n")[1].split("```")[0]
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=REPO)
    assert done.returncode == 0, done.stderr
    claimed = re.findall(r"# (\[\[.*\]\] \[\[.*\]\]|optimal [\d.]+ \[\])$", code, flags=re.MULTILINE)
    assert done.stdout.splitlines() == claimed
