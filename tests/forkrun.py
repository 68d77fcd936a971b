"""Start the real CLI as a *forked* child of a warm interpreter instead of a fresh ``python``.

Most of a CLI child's start-up is importing the same third-party libraries (scikit-learn, scipy,
pandas, Hydra, …: ~1.6 s on an idle 2-core machine, several seconds under load). A *zygote*, one
per test process (so one per xdist worker), imports them once; each command is then a fork of
it, so it is still a separate process with its own pid, environment, working directory, standard
streams, exit status and signal semantics — only the libraries are already in memory. Motorlab's
own modules are *not* preloaded: every child imports them from its own ``sys.path``
(``PYTHONPATH`` of the command), so a test that runs another checkout still runs that checkout's
code and gets that checkout's cache keys.

``run(cmd, ...)`` takes the same arguments as ``subprocess.run(cmd, cwd=, env=,
capture_output=True, text=True, timeout=, input=)`` and returns a ``CompletedProcess``. It forks
only commands it can reproduce exactly — ``[sys.executable, "-m", module, ...]``,
``[sys.executable, script.py, ...]`` and a console script whose ``#!`` line is this interpreter —
and only when the child's environment agrees with the zygote's on everything read while the
preloaded libraries were imported (locale, thread counts, MuJoCo/Matplotlib backends, ``PYTHON*``
other than ``PYTHONPATH``, HOME). Anything else goes to ``subprocess.run``. ``start(cmd, ...)``
runs a command in a background thread and returns a handle with ``poll()`` / ``communicate()``
(several commands at once). Tests that are about the process itself (signals, SIGKILL, its
start-up) call ``subprocess`` directly. ``MOTORLAB_TEST_FORK=0`` turns forking off everywhere.

What differs from a fresh interpreter, on purpose or unavoidably: the preloaded modules are in
``sys.modules`` (a test that looks for *which* libraries a command imports must start a real
process); the child's parent is the zygote, not the test; the string-hash seed is the zygote's
(every child of one zygote iterates a set of strings in the same order); NumPy's global random
state is reseeded from the OS in every child, as a fresh import would.
"""
from __future__ import annotations

import atexit
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

#: third-party modules the CLI imports (see `python -X importtime -m motorlab.pipeline run experiment=toy`)
PRELOAD = (
    "numpy", "scipy", "scipy.linalg", "scipy.optimize", "scipy.stats", "scipy.spatial", "scipy.interpolate",
    "scipy.sparse", "scipy.special", "scipy.ndimage", "scipy.fft", "scipy.integrate",
    "sklearn", "sklearn.base", "sklearn.utils", "sklearn.utils.validation", "sklearn.metrics", "sklearn.neighbors",
    "sklearn.ensemble", "sklearn.linear_model", "sklearn.neural_network", "sklearn.gaussian_process",
    "sklearn.preprocessing", "sklearn.decomposition", "sklearn.pipeline", "sklearn.model_selection",
    "skops", "skops.io", "joblib",
    "pandas", "pyarrow", "pyarrow.parquet", "pyarrow.compute",
    "omegaconf", "hydra", "hydra.utils", "hydra.core.global_hydra", "hydra.core.hydra_config",
    "hydra._internal.utils", "hydra._internal.hydra",
    "yaml", "jinja2", "tabulate", "tqdm", "mcap", "mcap.writer", "mujoco",
    "matplotlib", "matplotlib.pyplot", "matplotlib.patches", "matplotlib.collections",
)

#: environment variables that preloaded libraries (or the interpreter) read at start-up: a command
#: whose value differs from the zygote's is run by subprocess.run instead
_STARTUP_PREFIXES = ("PYTHON", "OMP_", "OPENBLAS_", "MKL_", "BLIS_", "NUMEXPR_", "MUJOCO_", "MPL", "SKLEARN_",
                     "SCIPY_", "NUMPY_", "ARROW_", "PYARROW_", "JOBLIB_", "LOKY_", "TQDM_", "LD_", "MALLOC_",
                     "LC_", "XDG_", "HYDRA_", "KMP_", "NPY_", "GLIBC_", "CUDA_", "PYGLFW_", "DISPLAY")
_STARTUP_NAMES = {"LANG", "LANGUAGE", "HOME", "TZ", "TMPDIR", "USER", "LOGNAME"}
_IGNORED = {"PYTHONPATH"}


def _startup_env(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k not in _IGNORED
            and (k in _STARTUP_NAMES or k.startswith(_STARTUP_PREFIXES))}


def _send(sock: socket.socket, obj) -> None:
    data = json.dumps(obj).encode()
    sock.sendall(struct.pack("!I", len(data)) + data)


def _recv(sock: socket.socket):
    head = b""
    while len(head) < 4:
        chunk = sock.recv(4 - len(head))
        if not chunk:
            raise EOFError
        head += chunk
    n = struct.unpack("!I", head)[0]
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return json.loads(data)


# -- client ---------------------------------------------------------------------------------------
class _Zygote:
    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="mlzyg-")
        self.path = os.path.join(self.dir, "sock")
        env = dict(_BASE_ENV)
        env.pop("PYTHONPATH", None)
        self.env = _startup_env(env)
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT, __file__, self.path],
                                     env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        line = self.proc.stdout.readline()   # "ready {environment}" once the libraries are imported
        if not line.startswith(b"ready "):
            raise RuntimeError("the fork server did not start")
        after = _startup_env(json.loads(line[6:]))
        #: variables the preloaded libraries set for themselves (scikit-learn's KMP_* setdefaults):
        #: a command may leave them unset, as a fresh interpreter would set them the same way
        self.own = {k: v for k, v in after.items() if k not in self.env}
        self.env = {k: v for k, v in after.items() if k not in self.own}
        self.pid = os.getpid()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for name in os.listdir(self.dir):
            os.unlink(os.path.join(self.dir, name))
        os.rmdir(self.dir)


_BOOT = ("import runpy, sys; f = sys.argv[1]; sys.argv = sys.argv[1:]; "
         "runpy.run_path(f, run_name='__zygote__')")

_BASE_ENV = dict(os.environ)   # the environment at collection, before any test changes it
_zygote: _Zygote | None = None
_lock = threading.Lock()
_disabled = False


def _get() -> _Zygote | None:
    global _zygote, _disabled
    if _disabled or os.environ.get("MOTORLAB_TEST_FORK", "1") == "0" or not hasattr(os, "fork"):
        return None
    with _lock:
        if _zygote is None or _zygote.pid != os.getpid() or _zygote.proc.poll() is not None:
            try:
                _zygote = _Zygote()
            except Exception:
                _disabled = True
                return None
            atexit.register(_zygote.close)
        return _zygote


def _interpreter(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            first = f.readline(512)
    except OSError:
        return None
    if not first.startswith(b"#!"):
        return None
    parts = first[2:].decode(errors="replace").split()
    return parts[0] if len(parts) == 1 else None


def _same_python(exe: str) -> bool:
    try:
        return os.path.samefile(exe, sys.executable) or os.path.realpath(exe) == os.path.realpath(sys.executable)
    except OSError:
        return False


def _plan(cmd: list[str]) -> dict | None:
    """How to reproduce ``cmd`` in a forked child, or None."""
    cmd = [os.fspath(c) for c in cmd]
    if not cmd:
        return None
    if _same_python(cmd[0]):
        if len(cmd) >= 3 and cmd[1] == "-m":
            return {"kind": "module", "target": cmd[2], "argv": [cmd[2]] + cmd[3:], "executable": cmd[0]}
        if len(cmd) >= 2 and not cmd[1].startswith("-") and cmd[1].endswith(".py"):
            return {"kind": "path", "target": os.path.abspath(cmd[1]), "argv": cmd[1:], "executable": cmd[0]}
        return None
    exe = _interpreter(cmd[0])
    if exe is not None and _same_python(exe) and os.path.isabs(cmd[0]):
        return {"kind": "path", "target": cmd[0], "argv": cmd, "executable": exe}
    return None


def _decode(data: bytes) -> str:
    import locale

    text = data.decode(locale.getpreferredencoding(False))
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _differs(env: dict[str, str], z: _Zygote) -> list[str]:
    """The start-up variables in which ``env`` and the zygote's environment disagree."""
    mine = _startup_env(env)
    return sorted(k for k in (mine.keys() | z.env.keys() | z.own.keys())
                  if mine.get(k) != z.env.get(k, z.own.get(k)) and not (k in z.own and k not in mine))


def _note(cmd, why: str) -> None:
    """``MOTORLAB_TEST_FORK_LOG=FILE``: one line per command that was not forked, and why."""
    log = os.environ.get("MOTORLAB_TEST_FORK_LOG")
    if log:
        with open(log, "a") as f:
            f.write(f"{os.environ.get('PYTEST_CURRENT_TEST', '?')}\t{why}\t{' '.join(map(str, cmd))[:200]}\n")


def run(cmd, *, cwd=None, env=None, timeout=None, input=None, capture_output=True, text=True,
        check=False, **kw) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, cwd=, env=, capture_output=True, text=True, timeout=, input=)``, forked
    from the warm zygote when that is exactly equivalent (see the module's docstring)."""
    env = dict(os.environ if env is None else env)
    plan = _plan(list(cmd)) if capture_output and text and not kw else None
    z = _get() if plan is not None else None
    differs = _differs(env, z) if z is not None else []
    if z is None or differs:
        _note(cmd, "not a command of this Python" if plan is None else "no zygote" if z is None else
              "environment differs in " + ", ".join(differs))
        return subprocess.run(cmd, cwd=cwd, env=env, timeout=timeout, input=input, capture_output=capture_output,
                              text=text, check=check, **kw)
    with tempfile.TemporaryDirectory(prefix="mlfork-") as d:
        out, err = os.path.join(d, "out"), os.path.join(d, "err")
        stdin = None
        if input is not None:
            stdin = os.path.join(d, "in")
            Path(stdin).write_bytes(input.encode() if isinstance(input, str) else input)
        req = dict(plan, cwd=os.path.abspath(os.fspath(cwd)) if cwd is not None else os.getcwd(), env=env,
                   stdin=stdin, stdout=out, stderr=err)
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            s.connect(z.path)
            _send(s, req)
            pid = _recv(s)["pid"]
            s.settimeout(timeout)
            try:
                status = _recv(s)
            except socket.timeout:
                try:
                    os.kill(pid, 9)
                except ProcessLookupError:
                    pass
                s.settimeout(None)
                _recv(s)
                raise subprocess.TimeoutExpired(cmd, timeout, output=_decode(Path(out).read_bytes()),
                                                stderr=_decode(Path(err).read_bytes()))
        finally:
            s.close()
        if "error" in status:   # the child could not even be set up (e.g. no such cwd): as subprocess would
            return subprocess.run(cmd, cwd=cwd, env=env, timeout=timeout, input=input, capture_output=True,
                                  text=True, check=check)
        p = subprocess.CompletedProcess(cmd, status["returncode"], _decode(Path(out).read_bytes()),
                                        _decode(Path(err).read_bytes()))
    if check:
        p.check_returncode()
    return p


class Started:
    """A command of :func:`run` started in a background thread, to run beside others (several
    CLI runs at once): ``poll()``, ``wait()``, ``communicate()`` and ``returncode`` as a
    ``subprocess.Popen`` with ``stdout=PIPE, stderr=PIPE, text=True`` has them. The command is
    the same separate process ``run`` starts; only its output is read when it ends."""

    def __init__(self, cmd, **kw):
        self.args = cmd
        self._result: subprocess.CompletedProcess | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(cmd, kw), daemon=True)
        self._thread.start()

    def _run(self, cmd, kw) -> None:
        try:
            self._result = run(cmd, **kw)
        except BaseException as e:  # noqa: BLE001  # raised again in the caller's thread
            self._error = e

    def _done(self) -> subprocess.CompletedProcess:
        if self._error is not None:
            raise self._error
        assert self._result is not None
        return self._result

    @property
    def returncode(self) -> int | None:
        return None if self._thread.is_alive() else self._done().returncode

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self._done().returncode

    def communicate(self, timeout: float | None = None) -> tuple[str, str]:
        self.wait(timeout)
        r = self._done()
        return r.stdout, r.stderr


def start(cmd, *, cwd=None, env=None, timeout=None) -> Started:
    """``run(cmd, ...)`` in a background thread (see :class:`Started`)."""
    return Started(cmd, cwd=cwd, env=env, timeout=timeout)


# -- server (runs as __zygote__ in the warm interpreter) ----------------------------------------------
def _child(req: dict, base_path: list[str], ok: int) -> None:
    """In the forked child: become the requested process, run it, exit as the interpreter would."""
    import importlib
    import runpy

    try:
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        fd = os.open(req["stdin"], os.O_RDONLY) if req["stdin"] else None
        if fd is not None:
            os.dup2(fd, 0)
            os.close(fd)
        for path, target in ((req["stdout"], 1), (req["stderr"], 2)):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(fd, target)
            os.close(fd)
    except OSError:
        os._exit(1)
    os.write(ok, b"1")   # set up: from here on the exit status is the command's
    os.close(ok)
    # as the interpreter builds sys.path: PYTHONPATH's entries made absolute (an empty one is the
    # working directory), duplicates dropped, then the script's (resolved) folder or, for -m, the
    # working directory in front
    raw = req["env"].get("PYTHONPATH")
    rest: list[str] = []
    for p in ([os.path.abspath(p) for p in raw.split(os.pathsep)] if raw else []) + base_path:
        if p not in rest:
            rest.append(p)
    first = os.getcwd() if req["kind"] == "module" else os.path.dirname(os.path.realpath(req["target"]))
    sys.path[:] = [first] + rest
    sys.argv = list(req["argv"])
    sys.orig_argv = [req["executable"]] + (["-m"] if req["kind"] == "module" else []) + list(req["argv"])
    sys.executable = req["executable"]
    importlib.invalidate_caches()
    if "numpy" in sys.modules:
        sys.modules["numpy"].random.seed()   # a fresh import seeds the global generator from the OS
    code = 0
    try:
        if req["kind"] == "module":
            runpy.run_module(req["target"], run_name="__main__", alter_sys=True)
        else:
            runpy.run_path(req["target"], run_name="__main__")
    except SystemExit as e:
        c = e.code
        if c is None:
            code = 0
        elif isinstance(c, int):
            code = c & 0xFF
        else:
            print(c, file=sys.stderr)
            code = 1
    except KeyboardInterrupt:
        import signal
        import traceback

        traceback.print_exc()
        sys.stderr.flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:
        sys.excepthook(*sys.exc_info())
        code = 1
    try:
        threading._shutdown()   # type: ignore[attr-defined]  # as the interpreter does before exit
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            if stream is None or stream.closed:   # closed by the program: nothing to flush
                continue
            try:
                stream.flush()
            except Exception:   # as the interpreter: a failed flush at exit makes the status 120
                code = 120 if code == 0 else code
    finally:
        os._exit(code)


def _monitor(conn: socket.socket, base_path: list[str]) -> None:
    req = _recv(conn)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        conn.close()
        os.close(r)
        _child(req, base_path, w)
    os.close(w)
    _send(conn, {"pid": pid})
    ok = os.read(r, 1)
    _, status = os.waitpid(pid, 0)
    if not ok:
        _send(conn, {"error": "setup"})
    else:
        _send(conn, {"returncode": os.waitstatus_to_exitcode(status)})


def serve(path: str) -> None:
    import importlib
    import select

    for name in PRELOAD:
        try:
            importlib.import_module(name)
        except Exception:
            pass
    base_path = [p for p in sys.path[1:]]   # without the zygote's own first entry
    parent = os.getppid()
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(64)
    sys.stdout.write("ready " + json.dumps(dict(os.environ)) + "\n")
    sys.stdout.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    while True:
        ready, _, _ = select.select([srv], [], [], 1.0)
        while True:   # reap finished monitors
            try:
                pid, _ = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                break
            if pid == 0:
                break
        if os.getppid() != parent:
            return
        if not ready:
            continue
        conn, _ = srv.accept()
        if os.fork() == 0:
            srv.close()
            try:
                _monitor(conn, base_path)
            finally:
                os._exit(0)
        conn.close()


if __name__ == "__zygote__":
    serve(sys.argv[1])
