"""Ctrl-C and SIGTERM stop launch/train.py cleanly: one line says how to resume, no
traceback, no actor process left, and the same command resumes from the checkpoint."""

import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _command(workdir, iterations=500):
    return [sys.executable, os.path.join(ROOT, "launch", "train.py"), "--recipe=scratch",
            "--task=relocate_apple", "--action_space=joints", f"--iterations={iterations}",
            "--episodes_per_iteration=4", "--time_limit=20", "--eval_every=1000",
            "--checkpoint_every=1", "--num_actors=2", f"--workdir={workdir}"]


def _group_alive(pgid) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_for_trials(process, trials, count=2):
    """Waits until the file `trials` (a search's journal, a progress log) holds `count`
    lines: the run's workers are busy."""
    deadline = time.time() + 300
    while time.time() < deadline and process.poll() is None:
        if os.path.exists(trials) and sum(1 for _ in open(trials)) >= count:
            return
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()[1]


def _stop(process, signum, whole_group: bool):
    """Sends `signum` (to the process group, as a terminal's Ctrl-C, or to the main
    process only, as `kill`); returns the exit code and stderr once the group is gone."""
    if whole_group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    _, stderr = process.communicate(timeout=120)
    deadline = time.time() + 30
    while _group_alive(process.pid) and time.time() < deadline:
        time.sleep(0.2)
    return process.returncode, stderr


def _last_clean_line(returncode, stderr) -> str:
    """The last stderr line of a cleanly stopped run (status 130, no traceback)."""
    assert returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    return stderr.replace("\r", "\n").strip().splitlines()[-1]


def _interrupt(workdir, signum):
    process = subprocess.Popen(
        _command(workdir), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True,  # its own group, as a terminal's job is
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # Three lines of progress.csv (a header, two iterations): its actor processes are up.
    _wait_for_trials(process, os.path.join(workdir, "progress.csv"), count=3)
    # Ctrl-C reaches the whole process group; SIGTERM the main process only.
    returncode, stderr = _stop(process, signum, whole_group=signum == signal.SIGINT)
    return returncode, stderr, _group_alive(process.pid)


@pytest.mark.heavy
@pytest.mark.parametrize("signum", [
    signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow)],  # 30 s each
    ids=["ctrl_c", "sigterm"])
def test_a_signal_stops_training_cleanly_and_the_command_resumes(tmp_path, signum):
    workdir = str(tmp_path / "run")
    returncode, stderr, left = _interrupt(workdir, signum)
    last = _last_clean_line(returncode, stderr)
    assert last.startswith("stopped: the checkpoint at iteration ") and "Resume with: " in last
    assert not left, "a process of the run outlived it"
    if signum == signal.SIGTERM:
        return  # the resume is the same after either signal: checked once
    done = int(last.split("iteration ")[1].split()[0])
    resumed = subprocess.run(_command(workdir, iterations=done + 1), cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed {workdir} at iteration {done}" in resumed.stderr
    assert f"iteration {done + 1}," in resumed.stdout


def test_a_stop_signal_inside_a_gc_callback_is_sent_again_not_dropped():
    """Python drops an exception raised in a garbage-collection callback (JAX has one):
    there the handler sends the signal again instead of raising into it."""
    import gc

    from synergy_suite import cli
    received, outcomes = [], []

    def callback(phase, info):
        if phase == "start" and not outcomes:
            try:
                cli.stop_as_ctrl_c(signal.SIGUSR1, sys._getframe())
                outcomes.append("returned")
            except KeyboardInterrupt:
                outcomes.append("raised")
    previous = signal.signal(signal.SIGUSR1, lambda signum, frame: received.append(signum))
    gc.callbacks.append(callback)
    try:
        gc.collect()
        deadline = time.time() + 5
        while not received and time.time() < deadline:
            time.sleep(0.01)
    finally:
        gc.callbacks.remove(callback)
        signal.signal(signal.SIGUSR1, previous)
    assert outcomes == ["returned"] and received == [signal.SIGUSR1]
    with pytest.raises(KeyboardInterrupt):  # anywhere else it stops at once
        cli.stop_as_ctrl_c(signal.SIGTERM, sys._getframe())


def test_a_stopped_run_returns_to_the_shell_even_when_an_exit_handler_blocks():
    """A thread that never ends (as a worker pool's manager can, once its workers are
    killed) would hold the interpreter's exit for ever: the watchdog ends it."""
    script = ("import threading, time\n"
              "from synergy_suite import cli\n"
              "threading.Thread(target=time.sleep, args=(600,)).start()\n"
              "cli.exit_interrupted('stopped: here', grace_s=1.0)\n")
    start = time.time()
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 130
    assert result.stderr.strip().splitlines()[-1] == "stopped: here"
    assert time.time() - start < 60  # not the thread's 600 s


def test_a_stopped_run_with_nothing_blocking_exits_through_the_normal_clean_up():
    script = ("import atexit\n"
              "from synergy_suite import cli\n"
              "atexit.register(print, 'cleaned up')\n"
              "cli.exit_interrupted('stopped: here', grace_s=60.0)\n")
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 130
    assert result.stdout.strip() == "cleaned up"  # os._exit would have skipped it


def _search_command(workdir):
    return [sys.executable, os.path.join(ROOT, "launch", "train.py"),
            "--task=relocate_apple", "--action_space=joints", "--time_limit=15",
            "--num_actors=2", "--search_budget=1", f"--workdir={workdir}"]


@pytest.mark.heavy
def test_ctrl_c_during_the_teacher_search_keeps_its_trials_and_leaves_no_worker(tmp_path):
    workdir = str(tmp_path / "run")
    process = subprocess.Popen(
        _search_command(workdir), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    trials = os.path.join(workdir, "teacher_trials.jsonl")
    _wait_for_trials(process, trials)
    last = _last_clean_line(*_stop(process, signal.SIGINT, whole_group=True))
    assert last.startswith("stopped: the teacher search's ") and "Resume with: " in last
    kept = int(last.split("search's ")[1].split()[0])
    assert kept >= 2 and kept == sum(1 for line in open(trials) if line.endswith("\n"))
    assert not _group_alive(process.pid), "a worker of the search outlived the run"


@pytest.mark.heavy
def test_sigterm_stops_the_experiment_during_a_teacher_search_and_leaves_no_worker(tmp_path):
    # SIGTERM reaches the main process only: its search workers must go with it.
    runs, out = tmp_path / "runs", tmp_path / "out"
    command = [sys.executable, os.path.join(ROOT, "launch", "experiment.py"), "--objects=apple",
               "--action_spaces=joints", "--seeds=0", "--num_actors=2", f"--workdir={runs}",
               f"--out={out}"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for_trials(process, runs / "apple_joints_seed0" / "teacher_trials.jsonl")
        last = _last_clean_line(*_stop(process, signal.SIGTERM, whole_group=False))
        assert last.startswith("stopped: 0 of 1 runs finished") and "Resume with: " in last
        assert not _group_alive(process.pid), "a worker of the search outlived the experiment"
        assert not out.exists()  # no table of an unfinished experiment
    finally:
        if _group_alive(process.pid):  # a failed check leaves nothing running either
            os.killpg(process.pid, signal.SIGKILL)
