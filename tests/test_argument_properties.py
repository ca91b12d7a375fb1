"""Property: any command line, with any values for its arguments, is either accepted or refused with one
``heurl: error: ARG: ...`` line and exit status 2, never a traceback (issue 19).

The command lines are drawn from the parser itself (every subcommand, its positionals and its options),
so a subcommand added later is covered without listing it here. Parsing runs in this process; the
commands that refuse quickly (a study init, and status, report, merge and export of folders that are no
result folders) run whole.
"""

from __future__ import annotations

import argparse
import itertools

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heurl.cli import command_parser, main

NASTY = ["", " ", "-", "0", "-0", "1", "-1", "2", "1e308", "-1e308", "1e-320", "nan", "inf", "-inf", "0x10",
         "1_000", "99999999999999999999", str(2**31), str(2**32), str(2**32 - 1), "1/0", "0/1", "2/1", "1/1",
         "3/2", "a/b", "host:0", "host:6379", "host:65536", "[::1]:6379", "[::1]", ":6379", "h :1", "a:b:c",
         "ray://h:1", "auto", "x" * 300, "x/" * 3000, "a\0b", "é", "🙂", "..", "../..", "/", "/sys/heurl",
         "~",
         "frozenlake", "final", "best", "local", "ray", ".gif", "x.gif", "x.mp4", "x.png", "x.txt"]
VALUES = st.one_of(st.sampled_from(NASTY), st.integers(-2**70, 2**70).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.text(max_size=10).filter(lambda t: not t.startswith("-")))


def leaf_parsers(parser: argparse.ArgumentParser, words: tuple = ()) -> list:
    """Every (command words, parser) whose parser takes arguments rather than a further subcommand."""
    subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subparsers:
        return [(words, parser)]
    return [leaf for name, sub in subparsers[0].choices.items() for leaf in leaf_parsers(sub, (*words, name))]


LEAVES = leaf_parsers(command_parser())


def arguments(parser: argparse.ArgumentParser, draw, value) -> list[str]:
    """A command line for ``parser``: each positional a value, some of its options with values."""
    argv = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if not action.option_strings:
            count = draw(st.integers(1, 3)) if action.nargs in ("+", "*") else 1
            argv += [draw(value) for _ in range(count)] if draw(st.integers(0, 9)) else []
            continue
        if draw(st.integers(0, 2)) == 0:
            continue
        flag = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:
            argv.append(flag)
        elif action.nargs in ("+", "*"):
            argv += [flag, *(draw(value) for _ in range(draw(st.integers(1, 3))))]
        else:
            argv += [flag, draw(st.sampled_from(action.choices)) if action.choices and draw(st.booleans())
                     else draw(value)]
    if draw(st.integers(0, 9)) == 0:  # a stray word or flag
        argv.insert(draw(st.integers(0, len(argv))), draw(st.sampled_from(["--nope", "extra", "-x", "--"])))
    return argv


def accepted_or_refused_in_one_line(call, capsys) -> int:
    try:
        status = call()
        status = 0 if isinstance(status, argparse.Namespace) else status
    except SystemExit as exit_:
        status = exit_.code
    captured = capsys.readouterr()
    if status == 0:
        return 0
    assert status == 2, captured
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("heurl: error: "), captured.err
    assert "Traceback" not in captured.err and len(lines[0]) < 700
    return status


@st.composite
def command_line(draw, leaves=tuple(LEAVES), value=VALUES) -> list[str]:
    words, parser = draw(st.sampled_from(leaves))
    return [*words, *arguments(parser, draw, value)]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=command_line())
def test_any_command_line_parses_or_is_refused_in_one_line(argv, capsys):
    accepted_or_refused_in_one_line(lambda: command_parser().parse_args(argv), capsys)


def test_the_property_reaches_every_subcommand():
    names = {" ".join(words) for words, _ in LEAVES}
    assert {"study run", "study check", "study report", "study status", "study merge", "study export",
            "study init", "tune", "policy evaluate", "policy render"} <= names


QUICK = [leaf for leaf in LEAVES if leaf[0] in (("study", "init"), ("study", "status"), ("study", "report"),
                                                ("study", "merge"), ("study", "export"))]
serial = itertools.count()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_commands_that_refuse_quickly_run_whole_and_refuse_in_one_line(data, tmp_path, monkeypatch, capsys):
    """Run whole, from a folder of their own (init writes NAME.yaml there): none of the values is a
    result folder, so status, report, merge and export must refuse; init may write its file."""
    folder = tmp_path / str(next(serial))
    (folder / "a_folder").mkdir(parents=True)
    (folder / "a_file").write_text("not a study")
    monkeypatch.chdir(folder)
    value = st.one_of(VALUES, st.sampled_from(["a_folder", "a_file", "a_file/x", "new"]))
    argv = data.draw(command_line(tuple(QUICK), value))
    status = accepted_or_refused_in_one_line(lambda: main(argv), capsys)
    assert status == 2 or argv[:2] == ["study", "init"], argv


@pytest.mark.parametrize("argv, line", [
    (["study", "run", "s.yaml", "--out", "o", "--scale", "1e308"], "--scale: 1e+308 makes every budget more"),
    (["tune", "t.yaml", "--check", "--scale", "1e308"], "--scale: 1e+308 makes every budget more"),
    (["study", "run", "s.yaml", "--out", "o", "--address", "head:port"],
     "--address: 'head:port' is not HOST:PORT"),
    (["study", "run", "s.yaml", "--out", "o", "--address", "head:70000"], "--address: 'head:70000' is not"),
    (["policy", "evaluate", "d", "r", "--episodes", "0"], "--episodes: 0 is not a number of episodes from 1"),
    (["policy", "render", "d", "r", "--out", "x.gif", "--seed", str(2**32)],
     "--seed: 4,294,967,296 is not a 32"),
    (["study", "check", "s.yaml", "--workers", "0"], "--workers: 0 is not a number of worker processes"),
    (["study", "run", "s.yaml", "--out", "o", "--chunk-runs", "-1"],
     "--chunk-runs: -1 is not a number of runs"),
    (["tune", "t.yaml", "--population", "1"], "--population: 1 is not a population size from 2"),
    (["study", "check", "x" * 300], "study: 'xxx"),
    (["study", "status", "a\0b"], "dir: holds a NUL byte"),
], ids=lambda v: v[-1][:12] if isinstance(v, list) else None)
def test_edges_of_the_arguments_are_refused_by_the_parser(argv, line, capsys):
    accepted_or_refused_in_one_line(lambda: command_parser().parse_args(argv), capsys)
    # the same call again, to read its line
    with pytest.raises(SystemExit):
        command_parser().parse_args(argv)
    assert capsys.readouterr().err.startswith(f"heurl: error: {line}")
