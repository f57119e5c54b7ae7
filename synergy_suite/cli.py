"""absl's app.run for the command-line front-ends, with errors a person can read.

A bad flag value or a usage error prints one line, `PROGRAM: error: PROBLEM (see
--help)`, on stderr and exits with status 2: no traceback, no page of help. SIGTERM
stops every script as Ctrl-C does (a KeyboardInterrupt, so worker pools are shut
down on the way out rather than orphaned); one the script does not handle itself
prints `PROGRAM: interrupted` and exits with status 130.
"""

import gc
import os
import signal
import sys
import threading

from absl import app, flags


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv else "synergy_suite"


def _fail(message: str):
    first = " ".join(str(message).split())  # one line, whatever the message held
    print(f"{_program()}: error: {first} (see --help)", file=sys.stderr)
    sys.exit(2)


def _parse_flags(argv):
    try:
        return flags.FLAGS(argv)
    except flags.Error as e:
        _fail(e)


def run(main):
    """Runs `main` as app.run does; flag errors and app.UsageError become one line."""
    def guarded(argv):
        for signum in (signal.SIGINT, signal.SIGTERM):  # both stop the run, never dropped
            signal.signal(signum, stop_as_ctrl_c)
        try:
            return main(argv)
        except app.UsageError as e:
            _fail(e)
        except KeyboardInterrupt:
            exit_interrupted(f"{_program()}: interrupted")

    app.run(guarded, flags_parser=_parse_flags)


EXIT_GRACE_S = 10.0


def exit_interrupted(message: str, grace_s: float = EXIT_GRACE_S):
    """Prints `message` (the last line a stopped run shows) and exits with status 130.

    The exit runs every normal clean-up, but an exit handler that waits on a thread of
    an interrupted worker pool can block for ever (concurrent.futures joins its
    manager thread at exit): a daemon watchdog ends the process after `grace_s`
    seconds, so a stopped run always returns to the shell."""
    print(message, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    watchdog = threading.Timer(grace_s, os._exit, (130,))
    watchdog.daemon = True
    watchdog.start()
    sys.exit(130)


def _exception_would_be_dropped(frame) -> bool:
    """Whether `frame` runs inside a garbage-collection callback (JAX registers one) or
    a __del__: Python reports an exception raised there as "ignored" and goes on."""
    callbacks = {getattr(c, "__code__", None) for c in gc.callbacks}
    while frame is not None:
        if frame.f_code in callbacks or frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def stop_as_ctrl_c(signum, frame):
    """A signal handler: raises KeyboardInterrupt, so SIGTERM stops a run as Ctrl-C
    does. Where the exception would be dropped (see above), the signal is sent again
    a moment later instead, so it is never lost."""
    if _exception_would_be_dropped(frame):
        retry = threading.Timer(0.05, os.kill, (os.getpid(), signum))
        retry.daemon = True
        retry.start()
        return
    raise KeyboardInterrupt


def define_mesh_flags():
    """--mesh, --scale, --mass, --density and --name, for a script that takes a user's
    object; returns a function giving them as a tasks.MeshObject (None without --mesh),
    or raising ValueError / MeshError naming the problem."""
    mesh = flags.DEFINE_string("mesh", None, "Your own object: a mesh file (STL, OBJ, "
                               "PLY, ...) instead of --task; the task is relocate_<name>.")
    scale = flags.DEFINE_float("scale", 1.0, "--mesh: file units to metres (0.001: mm).")
    mass = flags.DEFINE_float("mass", None, "--mesh: mass in kg (default: density x volume).")
    density = flags.DEFINE_float("density", None, "--mesh: density in kg/m^3 (default 500).")
    name = flags.DEFINE_string("name", None, "--mesh: the object's name (default: the file's).")

    def mesh_object():
        if mesh.value is None:
            for flag in (mass, density, name):
                if flag.value is not None:
                    raise ValueError(f"--{flag.name} describes a --mesh; give --mesh too")
            return None
        from synergy_suite.tasks import mesh_object as mesh_lib
        return mesh_lib.MeshObject.describe(mesh.value, scale=scale.value, mass=mass.value,
                                            density=density.value, name=name.value)
    return mesh_object


def define_object_build_flags():
    """--objects_cache and --object_budget, for a script that builds a --mesh's synergy
    space on demand; returns a function giving (cache folder, models.on_demand config)."""
    cache = flags.DEFINE_string(
        "objects_cache", os.path.join("runs", "objects"), "--mesh in a synergy space "
        "without --synergy_dir: where its grasp data and synergy space are built once and "
        "found again (one folder per mesh content and settings).")
    budget = flags.DEFINE_float(
        "object_budget", 1.0, "The on-demand build's grasps, clouds and training "
        "iterations as a share of the builders' defaults (0.25: about a quarter of its "
        "time, a poorer space).")

    def object_build():
        from synergy_suite.models import on_demand
        return cache.value, on_demand.OnDemandConfig().scaled(budget.value)
    return object_build


def print_report(report: str, out=None) -> None:
    """Prints a script's markdown report and, with `out`, writes it there atomically."""
    from synergy_suite import fileio
    print(report)
    if out:
        fileio.atomic_write(out, report.encode())
