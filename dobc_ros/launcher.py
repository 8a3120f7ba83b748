"""``dobc-launch``: run the four nodes as separate OS processes, optionally record a bag and plot it.

``--composed`` runs the four in one process instead (:mod:`dobc_ros.nodes.composed`):
faster, but a fault of one node ends them all (and ``--respawn`` restarts all four).
``--external-plant`` starts every node but the plant simulator (a robot, ``mujoco_robot`` or another
simulator is the plant, and counts a recorder in its ``start_after_subscribers``): the run then ends
when the plant's ``/clock`` reaches ``--duration`` (lockstep) or after ``--duration`` seconds of wall
time (real time), or on Ctrl-C; ``--record``, ``--csv`` and ``--plots`` work as without it.

Layers: :func:`main` (argparse) -> :func:`command` (prints, returns the exit
code) -> :class:`Launch` (raises :class:`LaunchError`).

Without ``--config`` it runs the default scenario (:func:`dobc_ros.configs.default_config`)
and says which config it used. On a terminal, a lockstep run draws a progress bar
of the plant's simulated time, read from ``/clock`` (:class:`ClockProgress`).

Exit codes (:class:`dobc_ros.exit_codes.ExitCode`): 0 the run completed, 1 bad
input or a node failed to start, 2 usage, 3 the plant diverged, 4 a node died
during the run (and was not respawned), 130 interrupted (Ctrl-C / SIGTERM). With ``--respawn`` a node that
dies is started again with the same arguments (the plant too in real time; in
lockstep a restarted plant would restart /clock at 0, so a dead plant ends the
run there). No child outlives the launcher:
children are ended by PID, and on Linux they also get SIGTERM if the launcher
itself is killed (PR_SET_PDEATHSIG).

``--transport udp-loopback`` runs every child on the shipped Fast DDS profile without shared memory (UDP on
127.0.0.1 only; :func:`transport_env`): with one process per node, a tool joining the graph then stalls the
nodes far less often (docs/PERFORMANCE.md, "Joiners without shared memory").

``--managed`` starts the controller and the observer as managed (lifecycle) nodes
(``managed: true``, :mod:`dobc_ros.ros.lifecycle`) and drives them itself: it
starts them (and the reference generator), triggers ``configure`` on both, then
``activate`` on both (``msg-tools lifecycle set``, the standard lifecycle services),
and only then starts the plant, so the loop starts with every node active, in
lockstep and in real time alike. A managed node that refuses ``configure`` ends the
launch with exit 1 (its log says why). A respawned managed node is driven again.
With ``--composed`` the plant is in the same process: it starts once its peers are
configured, and in real time runs with zero input until the controller is active.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .configs import DEFAULT_CONFIG, config_or_default
from .core.config import SCHEMA, load_params_file, validate
from .core.errors import DobcError
from .exit_codes import ExitCode
from .launch_table import COMPOSED, COMPOSED_BY_CONTROLLER, DEFAULT_NAMESPACE, TRANSPORTS, layout_problem, node_table, transport_variables
from .progress import Bar, wanted

#: the largest ROS_DOMAIN_ID the DDS port mapping allows (ROS 2 recommends 0..101)
MAX_DOMAIN_ID = 232
RECORDER = "recorder"


class LaunchError(DobcError):
    """The run could not be started or a node failed."""


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def transport_env(env: dict[str, str], transport: str, network: bool) -> dict[str, str]:
    """The DDS variables of the children: ``env`` with discovery kept on localhost unless ``network``.

    ``transport="udp-loopback"`` adds :func:`dobc_ros.launch_table.transport_variables` (the shipped Fast DDS
    profile: UDP on 127.0.0.1 only, no shared memory; discovery range SUBNET, which the profile's interface
    allowlist keeps on this machine).

    Raises
    ------
    LaunchError
        An unknown ``transport``; ``udp-loopback`` with ``network`` (they contradict each other) or with an
        ``RMW_IMPLEMENTATION`` other than rmw_fastrtps_cpp (only Fast DDS reads the profile).
    """
    out = dict(env)
    try:
        extra = transport_variables(transport, out)  # validates transport (launch_table.TRANSPORTS)
    except ValueError as exc:
        raise LaunchError(f"--{exc}") from None
    if extra:
        if network:
            raise LaunchError(f"--transport {transport} keeps DDS on 127.0.0.1; it contradicts --network")
        rmw = out.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        if rmw != "rmw_fastrtps_cpp":
            raise LaunchError(f"--transport {transport} is a Fast DDS profile; RMW_IMPLEMENTATION is {rmw}")
        out.update(extra)
        out.pop("ROS_LOCALHOST_ONLY", None)  # dropped rather than 0: Jazzy's rcl warns of it in every process
    elif not network:
        out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    else:
        # opt out of localhost even where the shell (or CI) exports it; an explicit OFF or SYSTEM_DEFAULT stays
        if out.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST") == "LOCALHOST":
            out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        out.pop("ROS_LOCALHOST_ONLY", None)
    return out


class Launch:
    """A set of child processes: the four nodes and, optionally, a bag recorder.

    Parameters
    ----------
    config : str
        ROS 2 parameters file, passed to every node with ``--params-file``.
    mode : {"lockstep", "realtime"}
    duration : float
        Simulated seconds; the plant stops there.
    record : str or None
        Bag folder to record every topic into.
    domain_id : int or None
        ROS_DOMAIN_ID for the children (default: inherit).
    network : bool
        Allow DDS discovery beyond localhost (default: localhost only).
    respawn : bool
        Restart a node that dies instead of ending the run.
    composed : bool
        Run the four nodes in one process (:mod:`dobc_ros.nodes.composed`) instead of one process each.
    managed : bool
        Start the controller and the observer as managed nodes and drive them to ``active`` (module docstring).
    transport : {"default", "udp-loopback"}
        The children's DDS transports (:func:`transport_env`).
    controller : str
        The controller node (:data:`dobc_ros.launch_table.CONTROLLERS`): the paper's, or the receding-horizon one.
    """

    def __init__(self, config: str, mode: str, duration: float, record: str | None = None,
                 domain_id: int | None = None, network: bool = False, respawn: bool = False,
                 namespace: str = DEFAULT_NAMESPACE, logdir: str | None = None, composed: bool = False,
                 external_plant: bool = False, managed: bool = False, transport: str = "default",
                 controller: str = "adaptive_fuzzy_controller") -> None:
        if composed and external_plant:
            raise LaunchError("--composed and --external-plant exclude each other: the composed process runs the plant")
        self.config = str(Path(config).resolve())
        self.mode = mode
        self.duration = duration
        self.record = record
        self.respawn = respawn
        self.composed = composed
        #: the process whose exit ends the run: the plant's, or the one process of all four
        #: the one process of ``--composed`` (its executable and module): the controller's
        self.composed_name = COMPOSED_BY_CONTROLLER.get(controller, COMPOSED)
        self.plant: str | None = None if external_plant else self.composed_name if composed else "plant_simulator"
        self.namespace = namespace
        self.env = transport_env(dict(os.environ), transport, network)
        if domain_id is not None:
            if not 0 <= domain_id <= MAX_DOMAIN_ID:
                raise LaunchError(f"--domain-id must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
            self.env["ROS_DOMAIN_ID"] = str(domain_id)
        self.env["PYTHONUNBUFFERED"] = "1"
        self.logdir = Path(logdir) if logdir else None
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.respawns: dict[str, int] = {}
        self.entries = {e.name: e for e in node_table(mode, duration, recorders=1 if record else 0, controller=controller)
                        if not (external_plant and e.name == "plant_simulator")}
        #: the managed nodes (``managed: true``), driven to active by :meth:`bring_up`
        self.managed = [name for name in self.entries if managed and name in SCHEMA["managed"].nodes]
        for name in self.managed:
            self.entries[name].parameters["managed"] = True

    def _cmd(self, name: str) -> list[str]:
        # The launcher's own values go in a second params file keyed by the node's full name: rcl lets a
        # node-specific key of the user's file beat `-p` (a wildcard), but not an exact key given later.
        return [sys.executable, "-m", f"dobc_ros.nodes.{name}", "--ros-args", "-r", f"__ns:={self.namespace}",
                "--params-file", self.config, "--params-file", str(self._overrides)]

    def _write_overrides(self) -> None:
        import yaml

        ns = self.namespace.rstrip("/")
        doc = {f"{ns}/{name}": {"ros__parameters": dict(e.parameters)} for name, e in self.entries.items()}
        fd, path = tempfile.mkstemp(prefix="dobc-launch-", suffix=".yaml")
        with os.fdopen(fd, "w") as fh:
            yaml.safe_dump(doc, fh)
        self._overrides = Path(path)

    def _spawn(self, name: str, cmd: list[str]) -> None:
        out = open(self.logdir / f"{name}.log", "ab") if self.logdir else None
        self.procs[name] = subprocess.Popen(cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT if out else None,
                                            preexec_fn=_die_with_parent)

    def start(self) -> None:
        """Start the recorder (if any), then the four nodes."""
        if self.logdir:
            self.logdir.mkdir(parents=True, exist_ok=True)
        self._write_overrides()
        if self.record:
            if Path(self.record).exists():
                raise LaunchError(f"bag {self.record} exists already, not overwriting")
            self._spawn(RECORDER, [sys.executable, "-m", "msg_tools.cli", "bag", "record", "-o", self.record, "-a", "--timeout", "60"])
        names = [self.composed_name] if self.composed else list(self.entries)
        # the plant's own process once the managed nodes are active (the composed process holds them all: at once)
        later = [self.plant] if self.managed and not self.composed and self.plant in names else []
        for name in names:
            if name not in later:
                self._spawn(name, self._cmd(name))
        self.bring_up(self.managed)
        for name in later:
            self._spawn(name, self._cmd(name))

    def bring_up(self, nodes: Sequence[str], timeout: float = 60.0) -> None:
        """``configure`` then ``activate`` the managed ``nodes`` (each step on all of them at once), through
        ``msg-tools lifecycle set`` and the nodes' lifecycle services.

        Raises
        ------
        LaunchError
            A node refused a transition (a refused configure: its log says why) or did not answer within ``timeout``.
        """
        ns = self.namespace.rstrip("/")
        for transition in ("configure", "activate"):
            calls = {name: subprocess.Popen([sys.executable, "-m", "msg_tools.cli", "lifecycle", "set", f"{ns}/{name}",
                                             transition, "--timeout", f"{timeout:g}"], env=self.env,
                                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                     for name in nodes}
            for name, call in calls.items():
                _, err = call.communicate(timeout=3 * timeout)
                if call.returncode != 0:
                    why = err.strip().splitlines()[-1] if err.strip() else f"exit {call.returncode}"
                    raise LaunchError(f"{name} refused {transition}: {why}"
                                      + self._log_tail(self.composed_name if self.composed else name))

    def wait(self, timeout: float, progress: ClockProgress | None = None) -> int:
        """Supervise until the plant exits; returns the exit code of the run."""
        start = time.monotonic()
        end = start + timeout
        while time.monotonic() < end:
            if progress is not None:
                progress.show()
            if self.plant is None:  # an external plant: its /clock (lockstep) or the wall clock ends the run
                if (progress.t if progress is not None else time.monotonic() - start) >= self.duration:
                    time.sleep(1.0)  # the answers to the last sample
                    return ExitCode.OK
            plant = self.procs[self.plant].poll() if self.plant is not None else None
            if plant is not None and not (self.respawn and self.mode == "realtime" and plant not in (0, 1, 3)):
                if plant not in (0, 1, 3):
                    print(f"dobc-launch: {self.plant} died (code {plant}); ending the run", file=sys.stderr)
                return {0: ExitCode.OK, 3: ExitCode.DIVERGED}.get(plant, ExitCode.NODE_DIED if plant != 1 else ExitCode.ERROR)
            for name, p in list(self.procs.items()):
                code = p.poll()
                if code is None or (name == self.plant and plant is None):
                    continue
                if code == 1 and name != RECORDER:
                    raise LaunchError(f"{name} exited with code 1 (bad parameters?)" + self._log_tail(name))
                if self.respawn and name != RECORDER:
                    self.respawns[name] = self.respawns.get(name, 0) + 1
                    print(f"dobc-launch: {name} died (code {code}); respawning", file=sys.stderr)
                    self._spawn(name, self._cmd(name))
                    self.bring_up([name] if name in self.managed else [])
                    continue
                print(f"dobc-launch: {name} died (code {code}); ending the run", file=sys.stderr)
                return ExitCode.NODE_DIED
            time.sleep(0.05)
        raise LaunchError(f"the run did not finish within {timeout:g} s of wall time")

    def _log_tail(self, name: str) -> str:
        if not self.logdir:
            return ""
        lines = (self.logdir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        return (": " + lines[-1]) if lines else ""

    def stop(self, grace: float = 5.0) -> None:
        """End every child by PID: SIGINT, then SIGKILL after ``grace`` seconds. The recorder goes last."""
        order = [n for n in self.procs if n != RECORDER] + ([RECORDER] if RECORDER in self.procs else [])
        for name in order:
            p = self.procs[name]
            if p.poll() is None:
                if name == RECORDER:
                    time.sleep(0.5)  # let the last messages arrive
                p.send_signal(signal.SIGINT)
            try:
                p.wait(grace)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(grace)
        if getattr(self, "_overrides", None):
            self._overrides.unlink(missing_ok=True)


class ClockProgress:
    """A progress bar of a lockstep run, fed by the plant's ``/clock`` (the simulated time).

    Lockstep time exists only in the plant, which publishes it on ``/clock``
    every sample; a best-effort, keep-last-1 subscription in a thread of the
    launcher is the one honest signal of how far the run is that needs no
    change in the nodes. It runs only when the bar is drawn (a terminal, not
    ``--quiet``) or an external plant's clock ends the run, in the children's domain and discovery range, and leaves
    rclpy's signal handlers out (the launcher handles Ctrl-C itself). Its cost
    was not resolved on the shared 2-core host: stepping 5000 samples took
    9.44 and 9.84 s with the bar, 8.47 and 9.33 s without (interleaved runs of
    ``dobc-launch --duration 5`` under ``script``, load average 8-11).
    """

    def __init__(self, duration: float, rate: float, env: dict[str, str], draw: bool = True) -> None:
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        for var in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "FASTDDS_DEFAULT_PROFILES_FILE",
                    "FASTRTPS_DEFAULT_PROFILES_FILE"):
            if var in env:
                os.environ[var] = env[var]
            else:
                os.environ.pop(var, None)
        self.duration, self.rate, self.draw = duration, rate, draw  # draw False: only follow /clock
        self.t = 0.0
        self.bar: Bar | None = None  # drawn from the first /clock on, so the start-up does not count in steps/s
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("dobc_launch_progress", context=self.context, enable_rosout=False,
                                      start_parameter_services=False)
        qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1)
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the context was shut down under it: the bar just stops
            pass

    def _on_clock(self, msg: Any) -> None:
        self.t = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def show(self) -> None:
        """Draw the newest simulated time (called from the launcher's supervision loop)."""
        if self.bar is None and self.t > 0.0:
            self.bar = Bar(int(round(self.duration * self.rate)), "dobc-launch lockstep", "step", self.draw)
        if self.bar is not None:
            self.bar.update_to(round(self.t * self.rate), f"t={self.t:.2f}/{self.duration:g} s")

    def close(self, completed: bool = False) -> None:
        """Stop the subscription and finish the bar's line (at the full count if the plant ``completed``
        ``stop_time``: the last ``/clock`` samples of a best-effort subscription may not have arrived)."""
        if completed:
            self.t = max(self.t, self.duration)
        self.show()
        if self.bar is not None:
            self.bar.close()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self.context.ok():
            self.context.shutdown()
        self.thread.join(timeout=2.0)


def _post(cmd: list[str], env: dict[str, str]) -> None:
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise LaunchError(p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"{' '.join(cmd)} failed")
    if p.stdout.strip():
        print(p.stdout.strip())


def command(config: str | None, mode: str, duration: float, record: str | None = None, plots: str | None = None,
            csv: str | None = None, domain_id: int | None = None, network: bool = False, respawn: bool = False,
            timeout: float | None = None, logdir: str | None = None, composed: bool = False, quiet: bool = False,
            external_plant: bool = False, managed: bool = False, transport: str = "default",
            controller: str = "adaptive_fuzzy_controller") -> int:
    """Run the node suite (``config`` None: the default scenario); print errors as one line; return the exit code."""
    try:
        if not duration > 0:
            raise LaunchError(f"--duration must be > 0, got {duration}")
        config = config_or_default(config, "dobc-launch", quiet)
        values, _ = validate(load_params_file(config, DEFAULT_NAMESPACE))
        why = layout_problem(values, controller)
        if why is not None:
            raise LaunchError(f"config {config}: {why}")
        if controller != "adaptive_fuzzy_controller" and (plots or csv):
            raise LaunchError("--plots and --csv read the paper's controller topics (virtual_control, tracking_error, "
                              "fuzzy_weights), which the receding controller does not publish: use --record")
        tmp = None
        if (plots or csv) and not record:
            tmp = tempfile.mkdtemp(prefix="dobc-bag-")
            record = str(Path(tmp) / "bag")
        launch = Launch(config, mode, duration, record, domain_id, network, respawn, logdir=logdir, composed=composed,
                        external_plant=external_plant, managed=managed, transport=transport, controller=controller)
        limit = timeout if timeout is not None else 60.0 + (30.0 if mode == "lockstep" else 2.0) * duration
        code: int = ExitCode.INTERRUPTED

        def on_term(signum: int, frame: object) -> None:
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, on_term)
        progress = None
        try:
            launch.start()
            if mode == "lockstep" and (wanted(quiet) or external_plant):  # an external plant's /clock ends the run
                progress = ClockProgress(duration, float(values["control_rate"]), launch.env, draw=wanted(quiet))
            code = launch.wait(limit, progress)
        except KeyboardInterrupt:
            code = ExitCode.INTERRUPTED
        finally:
            if progress is not None:
                progress.close(completed=code == ExitCode.OK)
            launch.stop()
            signal.signal(signal.SIGTERM, previous)
        outcomes: dict[int, str] = {ExitCode.OK: "completed", ExitCode.DIVERGED: "diverged", ExitCode.INTERRUPTED: "interrupted"}
        outcome = outcomes.get(code, "failed")
        print(f"dobc-launch: run {outcome} ({mode}, {duration:g} s){' -> ' + record if record and not tmp else ''}")
        if record and code in (ExitCode.OK, ExitCode.DIVERGED):
            if csv:
                _post([sys.executable, "-m", "msg_tools.cli", "bag", "export", record, "-o", csv], launch.env)
            if plots:
                _post([sys.executable, "-m", "msg_tools.cli", "bag", "plot", record, "-o", plots, "--config", config], launch.env)
        return code
    except DobcError as exc:
        print(f"dobc-launch: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR


def _domain_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise argparse.ArgumentTypeError(f"must be in 0..{MAX_DOMAIN_ID}: {text!r}")
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dobc-launch", description="Run the four dobc_ros nodes as separate processes (or, with --composed, in one).")
    p.add_argument("--config", help=f"ROS 2 parameters YAML file (default: the installed {DEFAULT_CONFIG})")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--duration", type=float, default=25.0, help="simulated seconds (default 25)")
    p.add_argument("--record", metavar="BAG", help="record every topic into this rosbag2 (MCAP) folder")
    p.add_argument("--plots", metavar="DIR", help="after the run, write Figures 1-6 and metrics.md from the bag")
    p.add_argument("--csv", metavar="FILE", help="after the run, export the bag to dobc-sim's CSV columns")
    p.add_argument("--domain-id", type=_domain_id, help=f"ROS_DOMAIN_ID for the nodes, 0..{MAX_DOMAIN_ID} (default: inherited)")
    p.add_argument("--network", action="store_true", help="allow DDS discovery beyond localhost (default: localhost only)")
    p.add_argument("--transport", choices=TRANSPORTS, default="default",
                   help="DDS transports of the nodes: Fast DDS's default (shared memory + UDP), or udp-loopback (UDP on "
                        "127.0.0.1 only, no shared memory: a tool joining the graph stalls the nodes far less often; "
                        "docs/PERFORMANCE.md)")
    p.add_argument("--respawn", action="store_true", help="restart a node that dies instead of ending the run")
    p.add_argument("--timeout", type=float, help="wall-clock limit [s] (default 60 + 30 x duration in lockstep)")
    p.add_argument("--log-dir", help="write each node's output to DIR/<node>.log")
    p.add_argument("--composed", action="store_true",
                   help="run the four nodes in one process (faster; no fault isolation between them)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar and no 'using config' line")
    p.add_argument("--managed", action="store_true",
                   help="controller and observer as managed (lifecycle) nodes, configured and activated by the launcher")
    p.add_argument("--controller", choices=("adaptive_fuzzy", "receding"), default="adaptive_fuzzy",
                   help="adaptive_fuzzy: the paper's controller; receding: the receding-horizon controller (beyond the "
                        "paper: knows the band, needs the analysis extra and observer_drive: applied_input; "
                        "docs/BEYOND_THE_PAPER.md section 6.8)")
    p.add_argument("--external-plant", action="store_true",
                   help="start every node but the plant simulator (a robot or mujoco_robot is the plant); the run ends "
                        "at --duration of its /clock (lockstep) or of wall time (realtime)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point."""
    a = parser().parse_args(argv)
    return command(a.config, a.mode, a.duration, a.record, a.plots, a.csv, a.domain_id, a.network, a.respawn,
                   a.timeout, a.log_dir, a.composed, a.quiet, a.external_plant, a.managed, a.transport,
                   f"{a.controller}_controller")


if __name__ == "__main__":
    sys.exit(main())
