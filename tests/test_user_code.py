"""A study's own Python is code that runs at import (issue 19): ``study check`` says so, and the import
is bounded: a file that loops forever is interrupted and named with its line, on the main thread and
off it, and a ``sys.exit`` in it is caught and named."""

import os
import subprocess
import sys
import threading
import time

import pytest
import yaml

from heurl.cli import main
from heurl.errors import ConfigError
from heurl.naming import resolve_import
from heurl.user_code import TIMEOUT_VARIABLE, import_timeout_s
from tests.test_user_heuristics import TINY_ENV, python_heuristic

LOOP = "import math\nx = 0\nwhile True: x = math.sqrt(x + 1)\n\n"  # line 3 runs forever
SLEEP = "import time\ntime.sleep(600)\n"
PHI = "def phi(obs):\n    return 0.0 * obs\n"


@pytest.fixture
def one_second(monkeypatch):
    monkeypatch.setenv(TIMEOUT_VARIABLE, "1")


@pytest.mark.parametrize("text, line", [(LOOP, 3), (SLEEP, 2)], ids=["a loop", "a sleep"])
def test_a_heuristic_file_that_never_finishes_importing_is_refused_naming_its_line(text, line, tmp_path,
                                                                                   one_second):
    before = {name for name in sys.modules if name.startswith("heurl_heuristic_h_")}  # other tests' h.py
    start = time.monotonic()
    with pytest.raises(ConfigError, match=rf"^heuristic.file: h.py did not finish importing in 1 s \(it "
                                          rf"was running line {line} of h.py\) \(fix its top-level code, or "
                                          rf"allow more time with {TIMEOUT_VARIABLE}=SECONDS\)$"):
        python_heuristic(tmp_path, text + PHI)
    assert time.monotonic() - start < 10
    kept = {name for name in sys.modules if name.startswith("heurl_heuristic_h_")}
    assert kept == before  # the half-imported module is not kept


def test_the_limit_holds_off_the_main_thread_too(tmp_path, one_second):
    """A worker thread gets no signal: the limit is raised inside it between two bytecodes."""
    errors = []

    def check():
        try:
            python_heuristic(tmp_path, LOOP + PHI)
        except ConfigError as error:
            errors.append(str(error))

    thread = threading.Thread(target=check)
    thread.start()
    thread.join(30)
    assert not thread.is_alive()
    assert errors and "did not finish importing in 1 s (it was running line 3 of h.py)" in errors[0]


def test_a_file_that_finishes_in_time_keeps_no_timer(tmp_path, one_second):
    import signal

    python_heuristic(tmp_path, "import time\ntime.sleep(0.2)\n" + PHI)
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGALRM) == signal.SIG_DFL
    time.sleep(1.2)  # no alarm left to go off


def test_sys_exit_at_import_is_refused_naming_the_file(tmp_path):
    with pytest.raises(ConfigError, match=r"^heuristic.file: h.py calls sys.exit\(3\) while it is imported "
                                          r"\(line 2 of h.py\)"):
        python_heuristic(tmp_path, "import sys\nsys.exit(3)\n" + PHI)


def test_a_module_by_import_path_is_bounded_and_its_exit_caught(tmp_path, one_second):
    (tmp_path / "loops_forever.py").write_text(LOOP)
    (tmp_path / "exits_early.py").write_text("raise SystemExit('bye')\n")
    with pytest.raises(ConfigError, match=r"^env.name: loops_forever did not finish importing in 1 s \(it "
                                          r"was running line 3 of loops_forever.py\)"):
        resolve_import("loops_forever:make_env", "env.name", str(tmp_path))
    with pytest.raises(ConfigError, match=r"^env.name: exits_early calls sys.exit\('bye'\) while it is "
                                          r"imported \(line 1 of exits_early.py\)"):
        resolve_import("exits_early:make_env", "env.name", str(tmp_path))


@pytest.mark.parametrize("value", ["0", "-1", "soon", "nan", "inf"])
def test_a_bad_time_limit_is_refused(value, monkeypatch):
    monkeypatch.setenv(TIMEOUT_VARIABLE, value)
    with pytest.raises(ConfigError, match=f"^{TIMEOUT_VARIABLE}: '{value}' is not a positive number of "
                                          "seconds"):
        import_timeout_s()


def heuristic_study(tmp_path, text: str):
    (tmp_path / "h.py").write_text(text)
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(dict(
        name="code", env=TINY_ENV, heuristic=dict(name="python", file="h.py", function="phi"),
        corruption=dict(error_rates=[0.0], no_heuristic_baseline=False), seeds=1,
        algorithms=[dict(name="qlearning", hyperparameters=dict(episodes=20, eval_every=10))])))
    return path


def test_study_check_says_that_it_runs_the_files_top_level_code(tmp_path, capsys):
    assert main(["study", "check", str(heuristic_study(tmp_path, PHI)), "--no-estimate"]) == 0
    assert "imports h.py (its top-level code runs)" in capsys.readouterr().out.splitlines()


def test_study_check_of_a_file_that_loops_ends_with_one_line(tmp_path):
    study = heuristic_study(tmp_path, LOOP + PHI)
    done = subprocess.run([sys.executable, "-m", "heurl.cli", "study", "check", str(study)],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, **{TIMEOUT_VARIABLE: "2"}))
    assert done.returncode == 2 and done.stdout == "", done
    assert done.stderr.splitlines() == ["heurl: error: heuristic.file: h.py did not finish importing in 2 s "
                                        "(it was running line 3 of h.py) (fix its top-level code, or allow "
                                        f"more time with {TIMEOUT_VARIABLE}=SECONDS)"]
