"""``fomuav run``: the distributed co-simulation, every part its own process.

    fomuav run [SCENARIO] [--clock lockstep|realtime] [--plant python|fmu[:PATH]] [--fmu-map FILE]
               [--strict] [--out DIR]
               [--zenoh-config FILE] [--zenoh-topology mesh|router] [--duration S]
               [--vehicle-processes one|per-uav|N] [--followers-per-process K]
               [--controller KIND] [--switching KIND]
               [--delay S] [--setpoint force|acceleration|attitude] [--on-process-loss abort|continue]

Default: Example 2, lockstep clock, Python plant, vehicles in one emulator process, a zenoh
mesh on 127.0.0.1. It starts the vehicles (``fomuav sitl``), one ``fomuav controller`` per
follower, one ``fomuav leader`` per leader, and holds the zenoh monitor (mesh) or the router
session itself; waits until every UAV process is alive (liveliness), runs, stops the vehicles,
then builds a RunResult from the logs (controllers/gather.py) and writes metrics, plots and
report with the same code as ``fomuav sim`` (fomuav_link.report.write_run_directory).

Run directory: the ``fomuav sim`` files (scenario.toml, metrics.json, timeseries.npz/.csv,
PNGs, report.md) plus ``vehicles/`` (vehicle_<i>.tlog, .npz, _summary.json), ``signals/``
(controller_<i>.npz, leader_<k>.npz), ``logs/`` (each process's stdout/stderr) and
``processes.json`` (the supervision outcome). Exit status: 0 completed; 1 a process was lost
(the message names it), a stall or a failed run; 2 bad input; 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from fomuav_link.controllers.vehicle_client import SIGNALS_EVERY
from fomuav_link.sitl.plants import parse_plant_spec

from fomuav_link._cli_sim import add_fmu_arguments
from fomuav_link._procenv import child_environment
from fomuav_link.errors import ConfigError, OutputError, ProcessLost
from fomuav_link.kinds import (
    CLOCK_KINDS,
    CONTROLLER_KINDS,
    MEMORY_KINDS,
    PROCESS_LOSS_POLICIES,
    SETPOINT_KINDS,
    SWITCHING_KINDS,
    VEHICLE_PROCESSES,
    ZENOH_TOPOLOGIES,
)
from fomuav_link.progress import Progress
from fomuav_link.scenario import (
    Scenario,
    SitlSpec,
    apply_overrides,
    dump_scenario_toml,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
)
from fomuav_link.transport.safe_io import EX_IOERR, describe_filesystem, is_output_failure, write_text
from fomuav_link.transport.signing import new_key, write_key_file

from .launcher import ProcessSpec, SupervisionResult, Supervisor, fomuav_argv
from .ports import free_port_block
from .preflight import check_output, check_scenario

__all__ = [
    "add_arguments",
    "main",
    "RunOptions",
    "DistributedRun",
    "build_plan",
    "run_distributed",
    "resolve_run_scenario",
]


def _vehicle_processes(text: str) -> str | int:
    if text in VEHICLE_PROCESSES:
        return text
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected one, per-uav or a number of processes, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"the number of vehicle processes must be >= 1, got {n}")
    return n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", nargs="?", default="example2", help="scenario TOML file or built-in name (default: example2)"
    )
    parser.add_argument("--clock", choices=CLOCK_KINDS, help="clock (default: the scenario's, lockstep)")
    parser.add_argument("--plant", default="python", help="vehicle plant: python (default) or fmu[:PATH]")
    add_fmu_arguments(parser)
    parser.add_argument("--out", type=Path, help="run directory (default: runs/run-<scenario>-<time>)")
    parser.add_argument("--zenoh-config", help="zenoh JSON5 config file for every UAV session (its settings win)")
    parser.add_argument(
        "--zenoh-topology",
        choices=ZENOH_TOPOLOGIES,
        help="peers in a mesh or clients of a router (default: scenario.zenoh.topology)",
    )
    parser.add_argument("--zenoh-port", type=int, help="zenoh base port (default scenario.zenoh.base_port)")
    parser.add_argument(
        "--sitl-port",
        type=int,
        help="vehicles' base UDP port, vehicle i on PORT + i (default scenario.sitl.base_port; left at PX4's 14540: a free block)",
    )
    parser.add_argument("--duration", type=float, help="simulated time, s")
    parser.add_argument("--dt", type=float, help="control step, s")
    parser.add_argument(
        "--vehicle-processes",
        type=_vehicle_processes,
        metavar="|".join(VEHICLE_PROCESSES) + "|N",
        help="one emulator for all vehicles (default), one process per vehicle, or N emulator processes",
    )
    parser.add_argument(
        "--followers-per-process",
        type=int,
        help="K follower controllers hosted by one process, vectorised (default scenario.run.followers_per_process, 1)",
    )
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, help="controller variant")
    parser.add_argument("--switching", choices=SWITCHING_KINDS, help="switching term of the sliding mode")
    parser.add_argument("--memory", choices=MEMORY_KINDS, help="fractional memory")
    parser.add_argument("--delay", type=float, help="communication delay on every link, s")
    parser.add_argument("--setpoint", choices=SETPOINT_KINDS, help="setpoint kind on MAVLink")
    parser.add_argument("--on-process-loss", choices=PROCESS_LOSS_POLICIES, help="default scenario.run.on_process_loss")
    parser.add_argument(
        "--start-timeout", type=float, help="s for every process to be alive (default scenario.run.start_timeout)"
    )
    parser.add_argument(
        "--signals-every",
        type=int,
        default=SIGNALS_EVERY,
        help="controllers send their signals to the vehicle (.tlog) every N steps; 0 never "
        f"(default {SIGNALS_EVERY}; every step is in signals/controller_<i>.npz)",
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="no MAVLink signing (default: every vehicle link signed with a fresh per-run key); "
        "any local process can then command the vehicles",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--no-csv", action="store_true", help="skip timeseries.csv")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress (phases and stepping progress on stderr otherwise)"
    )


def resolve_run_scenario(args) -> Scenario:
    """The scenario file, then the flags (one documented order)."""
    sc = apply_overrides(
        load_scenario(args.scenario),
        controller=args.controller,
        duration=args.duration,
        dt=args.dt,
        switching=args.switching,
        delay=args.delay,
        clock=args.clock,
        memory=args.memory,
    )
    data = scenario_to_dict(sc)
    for value, section, name in (
        (args.zenoh_topology, "zenoh", "topology"),
        (args.zenoh_port, "zenoh", "base_port"),
        (args.sitl_port, "sitl", "base_port"),
        (args.setpoint, "controller", "setpoint"),
        (args.vehicle_processes, "run", "vehicle_processes"),
        (args.followers_per_process, "run", "followers_per_process"),
        (args.on_process_loss, "run", "on_process_loss"),
        (args.start_timeout, "run", "start_timeout"),
        (True if getattr(args, "insecure", False) else None, "sitl", "insecure"),
    ):
        if value is not None:
            data.setdefault(section, {})[name] = value
    if args.sitl_port is None and data.get("sitl", {}).get("base_port", SitlSpec.base_port) == SitlSpec.base_port:
        # the vehicles bind (base_port + id): PX4's 14540 block belongs to `fomuav sitl` users and
        # to other runs on the machine, so a run takes a free block of its own
        n = len(data.get("followers", [])) + len(data.get("leaders", []))
        data.setdefault("sitl", {})["base_port"] = free_port_block(n)
    return parse_scenario(data)


@dataclass(frozen=True)
class RunOptions:
    """How to run a resolved scenario: ``plant`` spec, zenoh config file, signal decimation,
    ``wrap(name) -> prefix`` to start some processes differently (e.g. ``ip netns exec NS``),
    ``stall_s`` without progress before giving up, ``env`` for the children."""

    plant: str = "python"
    fmu_map: str | None = None
    strict: bool = False
    zenoh_config: str | None = None
    signals_every: int = SIGNALS_EVERY
    lease_ms: int = 3000
    stall_s: float = 60.0
    wrap: Callable[[str], tuple[str, ...]] | None = None
    env: dict | None = None
    extra_controller_args: tuple[str, ...] = ()


@dataclass
class DistributedRun:
    """What :func:`run_distributed` returns: the supervision outcome, the RunResult (None when the
    logs could not be read), metrics, and wall time split into start-up and run."""

    supervision: SupervisionResult
    result: object | None
    metrics: object | None
    out: Path
    info: dict = field(default_factory=dict)


def build_plan(
    sc: Scenario, scenario_file: Path, out: Path, opt: RunOptions, key_file: Path | None = None
) -> list[ProcessSpec]:
    """The processes of a run, in start order: vehicles, leaders, controllers; ``key_file``: the
    run's signing key for the vehicles and controllers (``--signing-key-file``)."""
    vdir, sdir, ldir = out / "vehicles", out / "signals", out / "logs"
    wrap = opt.wrap or (lambda name: ())
    specs = []
    # bind mode on the run's own port block (scenario.sitl.base_port), time from arming, the
    # scenario's duration: a co-simulation, not PX4's fixed ports (concurrent runs never collide)
    keyed = ("--signing-key-file", str(key_file)) if key_file is not None else ()
    sitl_common = (
        *("--scenario", str(scenario_file), "--log-dir", str(vdir), "--plant", opt.plant),
        *("--ports", "bind", "--port", str(sc.sitl.base_port), "--start", "armed", "--steps", str(sc.clock.steps)),
        *keyed,
    )
    sitl_common += (("--fmu-map", str(opt.fmu_map)) if opt.fmu_map else ()) + (("--strict",) if opt.strict else ())
    groups = sc.run.vehicle_groups(sc.follower_ids)
    for group in groups:
        if len(groups) == 1 and sc.run.vehicle_processes != "per-uav":
            name, who, log = "vehicles", ("--ids", ",".join(str(i) for i in group)), "vehicles.log"
        elif len(group) == 1:
            name, who, log = f"vehicle {group[0]}", ("--id", str(group[0])), f"vehicle_{group[0]}.log"
        else:
            tag = f"{group[0]}-{group[-1]}"
            name, who, log = f"vehicles {tag}", ("--ids", ",".join(str(i) for i in group)), f"vehicles_{tag}.log"
        specs.append(
            ProcessSpec(
                name,
                tuple(fomuav_argv("sitl", *who, *sitl_common)),
                ldir / log,
                (),
                wrap(name),
                finishes=False,
                batch=sc.clock.mode == "lockstep",  # in real time the emulator is the clock
            )
        )
    zen = ("--lease-ms", str(opt.lease_ms)) + (("--zenoh-config", opt.zenoh_config) if opt.zenoh_config else ())
    for lid in sc.leader_ids:
        name = f"leader {lid}"
        argv = fomuav_argv(
            *("leader", "--id", str(lid), "--scenario", str(scenario_file), "--out", str(sdir), *zen),
            *("--log-dir", str(vdir), "--port", str(sc.sitl.base_port)),
        )
        specs.append(ProcessSpec(name, tuple(argv), ldir / f"leader_{lid}.log", (lid,), wrap(name)))
    K = sc.run.followers_per_process
    fids = list(sc.follower_ids)
    for group in (fids[j : j + K] for j in range(0, len(fids), K)):  # K followers a process, id order
        tag = ",".join(str(f) for f in group)
        name = f"controller {tag}" if len(group) == 1 else f"controllers {tag}"
        argv = fomuav_argv(
            "controller",
            "--id",
            tag,
            "--scenario",
            str(scenario_file),
            "--out",
            str(sdir),
            "--signals-every",
            str(opt.signals_every),
            *zen,
            *keyed,
            *opt.extra_controller_args,
        )
        log = ldir / (f"controller_{tag}.log" if len(group) == 1 else f"controllers_{group[0]}-{group[-1]}.log")
        specs.append(ProcessSpec(name, tuple(argv), log, tuple(group), wrap(name)))
    return specs


def resolve_plant(spec: str) -> str:
    """The ``--plant`` spec the vehicle processes get: ``fmu`` becomes ``fmu:<the project's plant
    FMU>``, built once here (cached) so that vehicle processes do not race to build it."""
    return str(parse_plant_spec(spec).resolved())


def plant_contract(sc: Scenario, opt: RunOptions):
    """The plant FMU's contract (fmu/contract.py) for a resolved ``--plant`` spec, read here once
    before any process starts (BadFMUError, exit 2, for an unusable FMU or under ``strict``); None
    for the python plant (ConfigError if ``fmu_map`` or ``strict`` is given with it)."""
    from fomuav_link.sitl.plants import make_plant

    plant = make_plant(opt.plant, sc, fmu_map=opt.fmu_map, strict=opt.strict)  # no I/O yet
    contract = getattr(plant, "contract", None)
    if contract is not None and opt.strict:
        contract.check_strict()
    return contract


def _grace_s(sc: Scenario) -> float:
    """After a loss, long enough for the lost controller's vehicle to enter failsafe and log it."""
    if sc.clock.mode == "lockstep":
        return sc.sitl.lockstep_timeout + 0.5
    return max(sc.vehicle_of(i).setpoint_timeout for i in sc.follower_ids) + 0.5


def run_distributed(
    sc: Scenario,
    out: Path,
    opt: RunOptions = RunOptions(),
    *,
    progress: Progress | None = None,
    write_outputs: bool = True,
    plots: bool = True,
    csv: bool = True,
) -> DistributedRun:
    """Run ``sc`` as processes (see the module docstring) and write the run directory in ``out``;
    ``progress`` (default: quiet) is told the phases and the steps reached."""
    if progress is None:
        progress = Progress("run", sc.clock.dt, quiet=True)

    out = Path(out)
    warnings = check_scenario(sc)  # ScenarioError naming the field, before anything starts
    opt = replace(opt, plant=resolve_plant(opt.plant))
    contract = plant_contract(sc, opt)  # --strict refuses a foreign FMU here, before anything is written
    if contract is not None:
        print(contract.text(), file=sys.stderr, flush=True)  # once, at start
    info_io = {
        "warnings": warnings,
        "output_estimate_bytes": check_output(out, sc, plots=plots and write_outputs, csv=csv and write_outputs),
    }
    try:
        for sub in ("vehicles", "signals", "logs"):
            (out / sub).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(exc.filename or out, exc) from None
    scenario_file = write_text(out / "scenario.toml", dump_scenario_toml(sc))  # what every process reads
    signing = signing_mode(sc)
    key_file = None
    if signing == "per-run key":
        key_file = out / ".signing_key"
        key_file.unlink(missing_ok=True)  # a stale one from an interrupted run in the same directory
        write_key_file(key_file, new_key())
    try:
        run = _run_keyed(sc, out, opt, scenario_file, key_file, signing, progress, write_outputs, plots, csv, contract)
        run.info.update(info_io)
        return run
    finally:
        if key_file is not None:
            key_file.unlink(missing_ok=True)


def signing_mode(sc: Scenario) -> str:
    """How ``fomuav run`` signs the vehicle links: ``per-run key`` (default), ``scenario key``
    (``sitl.signing_key``) or ``off`` (``sitl.insecure`` / ``--insecure``)."""
    if sc.sitl.insecure:
        return "off"
    return "scenario key" if sc.sitl.signing_key else "per-run key"


def _run_keyed(
    sc, out, opt, scenario_file, key_file, signing, progress, write_outputs, plots, csv, contract
) -> DistributedRun:
    from fomuav_link.transport.zenoh_bus import ZenohBus, monitor_endpoints

    specs = build_plan(sc, scenario_file, out, opt, key_file)
    z = sc.zenoh
    n_uav = len(sc.followers) + len(sc.leaders)
    steps = sc.clock.steps
    wall0 = time.monotonic()
    info: dict = {
        "clock": sc.clock.mode,
        "plant": opt.plant,
        **({"plant_contract": contract.to_dict()} if contract is not None else {}),
        "zenoh_topology": z.topology,
        "vehicle_processes": sc.run.vehicle_processes,
        "processes": len(specs),
        "signing": signing,
    }
    mon_ep = monitor_endpoints(z.host, z.base_port, n_uav, z.topology, lease_ms=opt.lease_ms)
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    progress.phase(
        f"starting {len(specs)} processes ({len(sc.followers)} vehicles in "
        + ("one emulator" if sc.run.vehicle_processes == "one" else "their own processes")
        + f", {len(sc.leaders)} leader(s), {len(sc.followers)} controllers; logs in {out / 'logs'})"
    )
    with ZenohBus.open(z.run, mon_ep) as bus:
        sup = Supervisor(
            specs,
            bus,
            policy=sc.run.on_process_loss,
            grace_s=_grace_s(sc),
            stall_s=opt.stall_s,
            env=child_environment(opt.env),
            progress_uavs=sorted({sc.follower_ids[0], sc.follower_ids[-1]}),
            on_progress=lambda k: progress(k, steps),
        )
        with sup:
            sup.start()
            try:
                start_s = sup.wait_alive(
                    sc.run.start_timeout,
                    on_wait=lambda up, total, names: progress.waiting(f"{up}/{total} zenoh processes up", names),
                )
                if key_file is not None:
                    key_file.unlink(missing_ok=True)  # every process has read it
            except ProcessLost as exc:
                sup.stop()
                sres = SupervisionResult("process_lost", str(exc), sup._outcomes, 0.0)
                start_s = time.monotonic() - wall0
            except KeyboardInterrupt:
                sup.stop()
                sres = SupervisionResult("interrupted", "interrupted while starting", sup._outcomes, 0.0)
                start_s = time.monotonic() - wall0
            else:
                progress.phase(f"all {len(specs)} processes alive after {start_s:.1f} s")
                progress.stepping(steps)
                sres = sup.supervise(steps)
            if sres.status == "completed":
                progress(steps, steps)
            progress.close()
            progress.phase(f"{sres.status}; stopping the processes")
            sup.stop()
            sup.keep_log_tails()
            sres.start_s = start_s
        info["callback_errors_monitor"] = bus.callback_errors.count
    info["wall_s"] = time.monotonic() - wall0
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU of every process of the run (start-up included), from the kernel's accounting of our children
    info["children_cpu_s"] = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    info["run_wall_s"] = sres.elapsed_s
    info["start_s"] = sres.start_s
    from .interference import find_interference

    diverged = _vehicle_divergence(sc, out / "vehicles")
    if diverged is not None and sres.status != "interrupted":
        then = f"; then: {sres.message}" if sres.message else ""
        sres.status, sres.message = "diverged", diverged + then
    interference = find_interference(sc, out / "vehicles", out / "signals")
    info["interference"] = interference.to_dict()
    if interference.interfered and sres.status != "interrupted":
        then = f"; then: {sres.message}" if sres.message else ""
        sres.status, sres.message = "interfered", interference.message() + then
    from .realtime import realtime_quality

    rt = realtime_quality(sc, out / "vehicles", out / "signals")
    if rt is not None:
        info["realtime"], info["realtime_summary"] = rt.to_dict(), rt.message()
        if rt.degraded and sres.status == "completed":
            sres.status, sres.message = "degraded", rt.message()
    io = _child_output_failure(sres)
    if io is not None:
        sres.status, sres.message = "io_error", io
    result = metrics = None
    try:
        write_text(
            out / "processes.json",
            json.dumps({**sres.to_dict(), "interference": info["interference"]}, indent=2) + "\n",
        )
        if write_outputs:
            result, metrics = _write_results(sc, out, sres, info, plots, csv, progress, contract)
    except OSError as exc:
        if not is_output_failure(exc):
            raise
        first = exc if isinstance(exc, OutputError) else OutputError(exc.filename or out, exc)
        sres.status, sres.message = "io_error", io or str(first)
    return DistributedRun(sres, result, metrics, out, info)


def _vehicle_divergence(sc: Scenario, vehicles_dir: Path) -> str | None:
    """The message of the first vehicle whose emulator ended ``diverged`` (its summary), or None."""
    for i in sc.follower_ids:
        p = vehicles_dir / f"vehicle_{i}_summary.json"
        if p.exists():
            s = json.loads(p.read_text())
            if s.get("status") == "diverged":
                return s.get("message") or f"vehicle {i} diverged"
    return None


def _child_output_failure(sres: SupervisionResult) -> str | None:
    """The first process that exited EX_IOERR (it could not write its output), as one message:
    its own last line when its log could still take it, else what its file system says."""
    for o in sres.outcomes:
        if o.returncode == EX_IOERR:
            line = ""
            try:
                line = next(
                    (x for x in reversed(Path(o.log).read_text(errors="replace").splitlines()) if "io_error" in x), ""
                )
            except OSError:
                pass
            detail = (
                line.split("io_error: ", 1)[-1]
                if line
                else f"cannot write under {Path(o.log).parent.parent}: {describe_filesystem(o.log)}"
            )
            return f"{detail} ({o.name}, pid {o.pid}, stopped: exit {EX_IOERR})"
    return None


def _write_results(
    sc: Scenario, out: Path, sres: SupervisionResult, info: dict, plots: bool, csv: bool, progress: Progress, contract
):
    """statistics.json, then the RunResult and the run directory (metrics, series, plots, report)."""
    from fomuav_link.report import write_run_directory
    from fomuav_link.results import RunStatus

    from .gather import collect_result, run_statistics

    progress.phase("reading the logs (vehicles/, signals/)")
    info["statistics"] = run_statistics(sc, out / "vehicles", out / "signals")
    write_text(out / "statistics.json", json.dumps(info["statistics"], indent=2) + "\n")
    try:
        result = collect_result(
            sc,
            out / "vehicles",
            out / "signals",
            RunStatus(sres.status),
            sres.message,
            info,
            absent=contract.absent if contract is not None else (),
        )
    except ProcessLost as exc:  # the vehicles wrote no logs
        sres.message += f"; no result: {exc}"
        return None, None
    rtf = info["statistics"]["totals"].get("real_time_factor")
    if rtf is not None and sres.status == "completed":
        result.info["real_time_factor"] = rtf
    result.info["wall_time_s"] = sres.elapsed_s
    metrics, _ = write_run_directory(result, out, plots=plots, csv=csv, phase=progress.phase)
    return result, metrics


def main(args) -> int:
    from fomuav_link._cli_sim import default_out

    sc = resolve_run_scenario(args)
    for warning in check_scenario(sc):
        print(f"fomuav run: warning: {warning}", file=sys.stderr, flush=True)
    parse_plant_spec(args.plant)  # early ConfigError for bad specs
    if args.signals_every < 0:
        raise ConfigError(f"--signals-every: must be >= 0, got {args.signals_every}")
    out = args.out or default_out("run", sc, f"-{sc.controller.kind}")
    if sc.sitl.insecure:
        print(
            "fomuav run: WARNING: MAVLink signing is OFF (--insecure / sitl.insecure): any local process can "
            "command the vehicles; interference is still detected and ends the run 'interfered'",
            file=sys.stderr,
            flush=True,
        )
    progress = Progress(f"{sc.name}/{sc.controller.kind} ({sc.clock.mode})", sc.clock.dt, quiet=args.quiet)
    opt = RunOptions(
        plant=args.plant,
        fmu_map=str(args.fmu_map) if args.fmu_map else None,
        strict=args.strict,
        zenoh_config=args.zenoh_config,
        signals_every=args.signals_every,
    )
    run = run_distributed(sc, out, opt, progress=progress, plots=not args.no_plots, csv=not args.no_csv)
    s = run.supervision
    progress.close()
    if s.status == "io_error":  # one line: the path and the error (the disk may take no more)
        print(f"fomuav run: io_error: {s.message}", file=sys.stderr, flush=True)
        return 1
    rtf = run.result.info.get("real_time_factor") if run.result is not None and sc.clock.mode == "lockstep" else None
    print(
        f"{sc.name} / {sc.controller.kind} distributed ({len(run.supervision.outcomes)} processes, "
        f"{sc.clock.mode}, {args.plant} plant): {s.status} after {s.elapsed_s:.1f} s wall"
        + (f" (stepping at {rtf:.2f}x real time)" if rtf else "")
        + f", start-up {s.start_s:.1f} s"
    )
    if s.message:
        print(f"  {s.message}")
    for o in s.outcomes:
        if o.lost and o.log_tail:
            print(f"  last lines of {o.log} ({o.name}, {o.status}):")
            print("\n".join(f"    | {line}" for line in o.log_tail))
    if run.metrics is not None:
        from fomuav_link.report import summary_lines

        for line in summary_lines(run.metrics):
            print(f"  {line}")
    tot = run.info.get("statistics", {}).get("totals", {})
    if sc.clock.mode == "realtime" and tot:
        jit = tot.get("step_jitter_s", {})
        print(
            f"  real time: vehicle deadline misses (max over processes) {tot['vehicle_deadline_misses_max']}, "
            f"late steps {tot['vehicle_late_steps_max']}; controller deadline misses {tot['deadline_misses']:.0f}, "
            f"late neighbour samples {tot['late_neighbour_samples']:.0f}; step jitter p99 "
            f"{1e3 * jit.get('p99', float('nan')):.2f} ms; zenoh latency p50 "
            f"{1e3 * tot.get('latency_p50_s', float('nan')):.2f} ms, p99 {1e3 * tot.get('latency_p99_s', float('nan')):.2f} ms"
        )
    print(f"  run directory: {out}")
    if s.status == "interrupted":
        return 130
    return 0 if s.status == "completed" else 1
