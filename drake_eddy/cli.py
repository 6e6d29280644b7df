"""The ``drake-eddy`` command."""

import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog="drake-eddy", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    physics = commands.add_parser(
        "physics", help="print the canonical-case wrench table and plot the models (physics.md section 5)")
    physics.add_argument("--out", default="out/physics", help="output folder (default: %(default)s)")
    run = commands.add_parser("run", help="run a scenario and write its run folder")
    run.add_argument("--scenario_file", default="diagrams/rig.yaml", help="scenario YAML (default: %(default)s)")
    run.add_argument("--scenario_name", default="OpenLoopCopper", help="scenario in the file (default: %(default)s)")
    run.add_argument("--scenario_text", default=None, help="YAML mapping applied on top of the scenario")
    run.add_argument("--out", default=None, help="run folder (default: out/<scenario_name>)")
    run.add_argument("--meshcat", action="store_true",
                     help="the operator's page in Meshcat (localhost): Stop coils, Resume, Pause reference and the "
                          "live status; kept serving after the run. The replay is written either way")
    run.add_argument("--realtime_rate", type=float, default=None,
                     help="simulate at this multiple of real time (e.g. 1 to operate the run from the page; "
                          "default: the scenario's simulator.target_realtime_rate)")
    run.add_argument("--no_replay", action="store_true", help="do not record replay.html (no Meshcat at all)")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.add_argument("--graphviz", default=None, metavar="FILE",
                     help="also write the diagram's Graphviz to FILE (every run folder has diagram.dot)")
    calibrate = commands.add_parser(
        "calibrate-camera", help="camera intrinsics from chessboard images, written as an OpenCV YAML file")
    calibrate.add_argument("images", nargs="+", help="image files (PNG, JPEG, ...) showing the chessboard")
    calibrate.add_argument("--pattern", default="9x6", help="inner corners, columns x rows (default: %(default)s)")
    calibrate.add_argument("--square", type=float, required=True, help="chessboard square side [m]")
    calibrate.add_argument("--out", default=None, help="(default: hardware/calibration/camera.yaml; with --extrinsics "
                           "hardware/calibration/camera_pose.yaml)")
    calibrate.add_argument("--extrinsics", action="store_true",
                           help="instead: the camera's pose in the world from images of a ChArUco board lying face up "
                                "on the water, written as the fragment sensor: {camera: {X_PB: ...}}")
    calibrate.add_argument("--board", default="10x7", help="--extrinsics: ChArUco squares, columns x rows "
                           "(default: %(default)s; with 50 mm squares 0.50 x 0.35 m, an A2 print)")
    calibrate.add_argument("--marker", type=float, default=None, help="--extrinsics: marker side [m] "
                                                                      "(default: 0.7 square)")
    calibrate.add_argument("--dictionary", default="DICT_5X5_100", help="--extrinsics: ArUco dictionary of the board "
                           "(default: %(default)s; not the raft marker's DICT_4X4_50)")
    calibrate.add_argument("--board_center", default="0,0", help="--extrinsics: world x,y [m] of the board's centre "
                           "(default: %(default)s)")
    calibrate.add_argument("--board_yaw_deg", type=float, default=0.0,
                           help="--extrinsics: angle [deg] from world x to the board's x axis (its first "
                                "row of squares, "
                                "left to right as printed), about world z (default: %(default)s)")
    calibrate.add_argument("--board_height", type=float, default=0.0,
                           help="--extrinsics: world z [m] of the board's printed face (default: "
                                "%(default)s, the water)")
    calibrate.add_argument("--calibration", default=None, help="--extrinsics: OpenCV intrinsics file (default: the "
                           "scenario's sensor.calibration_file, else its camera's intrinsics)")
    calibrate.add_argument("--scenario_file", default="diagrams/rig.yaml", help="--extrinsics: (default: %(default)s)")
    calibrate.add_argument("--scenario_name", default="Rig", help="--extrinsics: (default: %(default)s)")
    driver = commands.add_parser("coil-driver", help="run the coil driver next to the amplifiers")
    driver.add_argument("--scenario_file", default="diagrams/rig.yaml", help="(default: %(default)s)")
    driver.add_argument("--scenario_name", default="Rig", help="scenario whose rig (coils, limits) to drive")
    driver.add_argument("--scenario_text", default=None, help="YAML applied on top (its rig section is used)")
    driver.add_argument("--backend", choices=("dry-run", "emulated"), default="dry-run",
                        help="amplifier backend (a lab adds its own in drake_eddy/hardware/); default: %(default)s")
    driver.add_argument("--lcm_url", required=True, help="LCM URL, e.g. udpm://239.255.76.67:7667?ttl=0")
    driver.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    emulate = commands.add_parser("emulate", help="the simulated rig speaking only the rig's LCM messages")
    rig = commands.add_parser("rig", help="the control stack against the rig (hardware station) in real time")
    for sub in (emulate, rig):
        sub.add_argument("--scenario_file", default="diagrams/square.yaml", help="(default: %(default)s)")
        sub.add_argument("--scenario_name", default="SquareCopper", help="(default: %(default)s)")
        sub.add_argument("--scenario_text", default=None)
        sub.add_argument("--lcm_url", required=True, help="LCM URL shared with the other processes")
        sub.add_argument("--duration", type=float, default=None, help="default: the scenario's")
        sub.add_argument("--graphviz", default=None, metavar="FILE", help="write the diagram's Graphviz to FILE")
    rig.add_argument("--out", default=None,
                     help="run folder for the run log (default: a new out/rig/YYYYmmdd-HHMMSS for every run)")
    rig.add_argument("--meshcat", action="store_true",
                     help="the operator's page in Meshcat (localhost): the tank, the coils and the estimated raft, "
                          "Stop coils, Resume, Pause reference and the live status")
    emulate.add_argument("--meshcat", action="store_true",
                         help="the emulated rig in Meshcat (localhost): the simulated raft and coils, their status, "
                              "and Stop coils / Resume holding the simulated coils off (an amplifier inhibit)")
    camera = commands.add_parser("camera", help="the camera process: frames to marker detections over LCM")
    camera.add_argument("--scenario_file", default="diagrams/square.yaml", help="(default: %(default)s)")
    camera.add_argument("--scenario_name", default="SquareCopper", help="(default: %(default)s)")
    camera.add_argument("--scenario_text", default=None, help="YAML on top, e.g. 'sensor: {device: \"1\"}'")
    camera.add_argument("--lcm_url", required=True, help="LCM URL shared with the other processes")
    camera.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    replay = commands.add_parser("replay", help="run the control stack on a run log's measurements")
    replay.add_argument("log", help="a run_log.jsonl written by a rig or emulated run")
    replay.add_argument("--graphviz", default=None, metavar="FILE", help="write the replay diagram's Graphviz to FILE")
    sweep = commands.add_parser("sweep", help="a grid of scenarios x seeds as independent trials, one CSV")
    sweep.add_argument("--scenario_file", default="diagrams/square.yaml", help="(default: %(default)s)")
    sweep.add_argument("--scenario_names", required=True, help="comma-separated scenario names")
    sweep.add_argument("--seeds", default="0-4", help="seeds, e.g. 0-4 or 0,3,7 (default: %(default)s)")
    sweep.add_argument("--scenario_text", default="", help="YAML applied to every trial")
    sweep.add_argument("--out", default="out/sweep", help="(default: %(default)s)")
    sweep.add_argument("--workers", type=int, default=2, help="processes, or LocalCluster workers (default: 2)")
    sweep.add_argument("--dask", default=None, help="a Dask scheduler address, or 'local' for a LocalCluster")
    coils = commands.add_parser("calibrate-coils", help="each Omnimagnet's gain matrix from magnetometer samples")
    coils.add_argument("samples", help="CSV: coil,i_x,i_y,i_z,p_x,p_y,p_z,b_x,b_y,b_z (A, m, T; one coil per row)")
    coils.add_argument("--scenario_file", default="diagrams/rig.yaml", help="(default: %(default)s)")
    coils.add_argument("--scenario_name", default="Rig", help="scenario whose coils to calibrate "
                                                              "(default: %(default)s)")
    coils.add_argument("--fit_positions", action="store_true", help="also fit each coil's dipole centre")
    coils.add_argument("--out", required=True, help="YAML fragment rig: {coils: [...]}")
    drag = commands.add_parser("identify-drag", help="the water-drag coefficients from a run's measured motion")
    drag.add_argument("run", help="a run folder (log.npz + scenario.yaml) or a rig run log run_log.jsonl")
    drag.add_argument("--window", type=float, default=10.0, help="length [s] of the integration windows (default: 10)")
    drag.add_argument("--max_relative_error", type=float, default=0.25,
                      help="a term with a larger relative standard error is left at its prior (default: 0.25)")
    drag.add_argument("--out", required=True, help="YAML fragment drag: {...}")
    canonical = commands.add_parser("fit-canonical", help="a canonical model of one object from force-torque samples")
    canonical.add_argument("wrenches", help="CSV: "
                                            "p_x,p_y,p_z,axis_x,axis_y,axis_z,M,f_hz,tau_x,tau_y,tau_z,f_x,f_y,f_z")
    canonical.add_argument("--radius", type=float, default=None,
                           help="reference radius [m] of the object (default: the scenario object's)")
    canonical.add_argument("--conductivity", type=float, default=None,
                           help="reference conductivity [S/m] (default: the scenario object's)")
    canonical.add_argument("--scenario_file", default="diagrams/rig.yaml", help="(default: %(default)s)")
    canonical.add_argument("--scenario_name", default="Rig", help="(default: %(default)s)")
    canonical.add_argument("--modes", type=int, default=None,
                           help="relaxation modes per canonical value (default: one per octave around the data)")
    canonical.add_argument("--out", required=True, help="the model file (YAML), for controller.canonical_model")
    args = parser.parse_args(argv)
    if args.command == "calibrate-coils":
        return calibrate_coils_command(args)
    if args.command == "identify-drag":
        return identify_drag_command(args)
    if args.command == "fit-canonical":
        return fit_canonical_command(args)
    if args.command == "sweep":
        return sweep_command(args)
    if args.command == "replay":
        return replay_command(args)
    if args.command == "coil-driver":
        return coil_driver_command(args)
    if args.command == "camera":
        return camera_command(args)
    if args.command in ("emulate", "rig"):
        return realtime_command(args)
    if args.command == "calibrate-camera":
        return calibrate_command(args)
    if args.command == "physics":
        from drake_eddy import physics_report
        physics_report.run(args.out)
    elif args.command == "run":
        return run_command(args)
    return 0


def coil_driver_command(args):
    import logging

    # The process next to the amplifiers loads no pydrake: the rig section is read with PyYAML alone.
    from drake_eddy.hardware.coil_driver import (
        CoilDriver,
        CommandsAlreadyStreaming,
        DryRunBackend,
        EmulatedBackend,
        run_coil_driver,
    )
    from drake_eddy.hardware.network import interface_problem
    from drake_eddy.rig_config import RigConfigError, load_rig_config

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        rig = load_rig_config(args.scenario_file, args.scenario_name, args.scenario_text)
    except RigConfigError as e:
        print(f"drake-eddy coil-driver: {e}", file=sys.stderr)
        return 2
    backend = (DryRunBackend if args.backend == "dry-run" else EmulatedBackend)(len(rig.coils))
    problem = interface_problem(args.lcm_url, rig.network_interface)
    if problem and getattr(backend, "drives_hardware", False):
        print(f"drake-eddy coil-driver: refusing to drive the amplifiers: {problem}", file=sys.stderr)
        return 2
    if problem:
        logging.getLogger("drake_eddy.coil_driver").warning("%s (the %s backend drives nothing: carrying on)",
                                                             problem, args.backend)
    driver = CoilDriver.from_rig(rig, backend)
    try:
        run_coil_driver(driver, lcm_url=args.lcm_url, duration_s=args.duration, rate_hz=rig.driver_rate_hz,
                        status_rate_hz=rig.status_rate_hz)
    except CommandsAlreadyStreaming as e:
        print(f"drake-eddy coil-driver: {e}", file=sys.stderr)
        return 3
    print(f"coil driver stopped: coils zeroed and inhibited; {driver.rejected_count} commands rejected, "
          f"{driver.decode_errors} undecodable packets dropped, {driver.loop_overruns} loop overruns")
    return 0


def camera_command(args):
    import logging

    from drake_eddy.camera_process import run_camera
    from drake_eddy.scenario import ScenarioError, load_scenario

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        scenario = load_scenario(args.scenario_file, args.scenario_name, args.scenario_text)
        print(f"drake-eddy camera: reading {scenario.sensor.device!r}, publishing marker detections on {args.lcm_url}")
        process = run_camera(scenario, args.lcm_url, duration_s=args.duration)
    except (ScenarioError, ValueError) as e:
        print(f"drake-eddy camera: {e}", file=sys.stderr)
        return 2
    counts = process.counts
    print(f"camera stopped: {counts['frames']} frames, {counts['accepted']} detections accepted, "
          f"{counts['rejected']} rejected")
    return 0


def realtime_command(args):
    """``emulate``: the emulated rig alone; ``rig``: hardware station + control stack. Both in real time."""
    import logging

    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from drake_eddy.control_stack import MakeControlStack
    from drake_eddy.scenario import ScenarioError, load_scenario
    from drake_eddy.stations.contract import ConnectControlStack
    from drake_eddy.stations.emulator import MakeEmulator
    from drake_eddy.stations.hardware_station import MakeHardwareStation

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        scenario = load_scenario(args.scenario_file, args.scenario_name, args.scenario_text)
        builder = DiagramBuilder()
        lcm = DrakeLcm(args.lcm_url)  # the receivers poll it; every message is judged by receive time
        if args.command == "emulate":
            meshcat = make_meshcat() if args.meshcat else None
            emulator = builder.AddSystem(MakeEmulator(scenario, lcm, meshcat))
            if meshcat is not None:
                from drake_eddy.meshcat_view import SetRigView
                from drake_eddy.operator_page import AddEmulatorPage

                SetRigView(meshcat)
                AddEmulatorPage(builder, meshcat, scenario, emulator)
                print(f"Meshcat: {meshcat.web_url()}")
        elif scenario.controller is None and scenario.open_loop is not None:
            out = open_loop_rig(builder, scenario, lcm, args.out)  # the coast-down of identify-drag
        else:
            station = builder.AddSystem(MakeHardwareStation(scenario, lcm))
            stack = builder.AddSystem(MakeControlStack(scenario))
            ConnectControlStack(builder, station, stack)
            from drake_eddy.experiment import AddRunLogger
            from drake_eddy.scenario import dump_scenario

            out = rig_run_folder(args.out)  # checked here: an unwritable path stops before the run
            (out / "scenario.yaml").write_text(dump_scenario(scenario))
            page = None
            if args.meshcat:
                from drake_eddy.experiment import AddEstimateOverlay
                from drake_eddy.meshcat_view import DrawRig, SetRigView
                from drake_eddy.operator_page import AddOperatorPage

                meshcat = make_meshcat()
                SetRigView(meshcat)
                DrawRig(meshcat, scenario)
                AddEstimateOverlay(builder, meshcat, scenario, station, stack)
                page = AddOperatorPage(builder, meshcat, scenario, station, stack)
                print(f"Meshcat: {meshcat.web_url()}")
            AddRunLogger(builder, scenario, out / "run_log.jsonl", station, stack,
                         operator=page.operator if page else None)
            print(f"run log: {out / 'run_log.jsonl'} (flushed as it goes)")
    except (ScenarioError, ValueError, OSError) as e:
        print(f"drake-eddy {args.command}: {e}", file=sys.stderr)
        return 2
    diagram = builder.Build()
    write_graphviz(diagram, args.graphviz)
    if args.command == "rig":
        (out / "diagram.dot").write_text(diagram.GetGraphvizString(max_depth=2))
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(1.0)
    duration = args.duration or scenario.duration
    print(f"drake-eddy {args.command}: running {duration:g} s in real time on {args.lcm_url}")
    try:
        simulator.AdvanceTo(duration)
    except KeyboardInterrupt:
        print(f"drake-eddy {args.command}: interrupted at {simulator.get_context().get_time():.1f} s; commands "
              "stop, so the coil driver's watchdog switches the coils off", file=sys.stderr)
        return 130
    except RuntimeError as e:  # e.g. the coil driver reports another rig (RigMismatch)
        print(f"drake-eddy {args.command}: stopped: {e}", file=sys.stderr)
        return 2
    if args.command == "rig" and scenario.controller is not None:
        write_rig_summary(scenario, out)
    return 0


def open_loop_rig(builder, scenario, lcm, out):
    """The rig driven by an open-loop scenario's commands (e.g. DragCoastDown: a schedule, then coils
    off) instead of a control stack: the hardware station, the commands' source and a RunLogger of the
    marker measurements, the realised dipoles, the coil health and the commands (the channels
    ``drake-eddy identify-drag`` reads) at the sensor rate. Returns the run folder (rig_run_folder)."""
    from drake_eddy.experiment import AddOpenLoopSource
    from drake_eddy.scenario import dump_scenario
    from drake_eddy.signals import COMMAND_SIZE, HEALTH_SIZE, MEASUREMENT_SIZE
    from drake_eddy.stations import contract
    from drake_eddy.stations.hardware_station import MakeHardwareStation
    from drake_eddy.systems.run_logger import RunLogger

    if scenario.sensor.kind != "ideal":
        raise ValueError("an open-loop rig run logs the camera process's marker detections: sensor.kind must be "
                         "'ideal' (marker detections over LCM)")
    folder = rig_run_folder(out)
    (folder / "scenario.yaml").write_text(dump_scenario(scenario))
    station = builder.AddSystem(MakeHardwareStation(scenario, lcm))
    source = AddOpenLoopSource(builder, scenario)
    builder.Connect(source.get_output_port(), station.GetInputPort(contract.DIPOLE_COMMANDS))
    n = len(scenario.rig.coils)
    channels = {"measurement": MEASUREMENT_SIZE, "dipoles": COMMAND_SIZE * n, "health": HEALTH_SIZE * n,
                "commands": COMMAND_SIZE * n}
    logger = builder.AddNamedSystem("run_logger", RunLogger(folder / "run_log.jsonl", channels,
                                                            1.0 / scenario.sensor.rate_hz,
                                                            header={"scenario": dump_scenario(scenario)}))
    for name, port in (("measurement", contract.MARKER_MEASUREMENT), ("dipoles", contract.DIPOLES),
                       ("health", contract.COIL_HEALTH)):
        builder.Connect(station.GetOutputPort(port), logger.GetInputPort(name))
    builder.Connect(source.get_output_port(), logger.GetInputPort("commands"))
    what = "its schedule" if scenario.open_loop.schedule else "fixed commands"
    print(f"run log: {folder / 'run_log.jsonl'} (flushed as it goes; open loop: {what})")
    return folder


def write_rig_summary(scenario, out):
    """summary.json of a rig run folder, from its run log (analysis.rig_run_summary); printed too."""
    import json

    from drake_eddy.analysis import rig_run_summary
    from drake_eddy.systems.run_logger import read_run_log

    _, channels, times = read_run_log(out / "run_log.jsonl")
    if not len(times):
        return
    summary = rig_run_summary(scenario, channels, times)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    tracking = summary["estimate_tracking"]
    if tracking["position_error_mean_m"] is not None:
        print(f"rig run {summary['duration_s']:.1f} s: estimated object against the reference, position error mean "
              f"{tracking['position_error_mean_m'] * 1e3:.3f} mm, max {tracking['position_error_max_m'] * 1e3:.3f} mm;"
              f" coils on {summary['coils_on_fraction'] * 100:.0f}% of the time; wrote {out / 'summary.json'}")


def rig_run_folder(out):
    """The rig run's folder (a Path): ``out``, or a new out/rig/YYYYmmdd-HHMMSS; created and checked to
    be writable (OSError with the reason otherwise)."""
    import time
    from pathlib import Path

    folder = Path(out) if out else Path("out/rig") / time.strftime("%Y%m%d-%H%M%S")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".writable"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise OSError(f"--out {folder}: cannot write the run folder there ({e.strerror or e})") from e
    return folder


def make_meshcat():
    """A Meshcat server bound to localhost only (pydrake's default listens on every interface)."""
    from pydrake.geometry import Meshcat, MeshcatParams

    return Meshcat(MeshcatParams(host="localhost"))


def write_graphviz(diagram, path):
    """Writes ``diagram``'s Graphviz (two levels deep) to ``path``, if a path is given."""
    if path:
        from pathlib import Path

        Path(path).write_text(diagram.GetGraphvizString(max_depth=2))
        print(f"diagram: {path}")


def parse_seeds(text):
    """Seeds from "0-4" or "0,3,7" (or a mix)."""
    seeds = []
    for part in text.split(","):
        if "-" in part:
            low, high = (int(v) for v in part.split("-"))
            seeds.extend(range(low, high + 1))
        elif part.strip():
            seeds.append(int(part))
    return seeds


def sweep_command(args):
    from drake_eddy.sweep import grid, run_sweep

    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        print(f"drake-eddy sweep: --seeds must look like 0-4 or 0,3,7, got {args.seeds!r}", file=sys.stderr)
        return 2
    names = [n.strip() for n in args.scenario_names.split(",") if n.strip()]
    rows = run_sweep(grid(args.scenario_file, names, seeds, args.scenario_text), args.out, args.workers, args.dask)
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows)} trials in {args.out}/results.csv, {len(failed)} failed")
    return 0


def replay_command(args):
    from drake_eddy.replay import describe_command, replay_run

    try:
        replay = replay_run(args.log, graphviz=args.graphviz)
    except (OSError, KeyError, ValueError, IndexError) as e:
        print(f"drake-eddy replay: cannot replay {args.log}: {e}", file=sys.stderr)
        return 2
    times, difference = replay.times, replay.difference
    print(f"replayed {len(times)} samples ({times[-1] if len(times) else 0:.2f} s): largest command difference "
          f"{difference:.3g} (0: the stack reproduces the run)")
    if len(replay.change_times) or replay.fed:
        print(f"compared: the commands at the {len(times)} samples and at the run's {len(replay.change_times)} "
              f"command changes, up to t = {replay.horizon:.3f} s; fed: {', '.join(replay.fed)}, each from the "
              "time the stack read it")
    first = replay.first_difference()
    if first is not None:
        t, index, logged, replayed = first
        print(f"first difference at t = {t:.6f} s: {describe_command(index)}, run {logged:.9g}, replay {replayed:.9g}")
    for sentence in replay.unreproduced:
        print(f"not reproduced: {sentence}")
    return 0 if difference == 0 else 1


def calibrate_coils_command(args):
    from drake_eddy.calibration.commands import calibrate_coils

    return calibrate_coils(args)


def identify_drag_command(args):
    from drake_eddy.calibration.commands import identify_drag

    return identify_drag(args)


def fit_canonical_command(args):
    from drake_eddy.calibration.commands import fit_canonical

    return fit_canonical(args)


def calibrate_extrinsics_command(args):
    from drake_eddy.calibration.commands import calibrate_extrinsics

    return calibrate_extrinsics(args)


def calibrate_command(args):
    if args.extrinsics:
        return calibrate_extrinsics_command(args)
    args.out = args.out or "hardware/calibration/camera.yaml"
    import cv2

    from drake_eddy.perception.marker_pose import calibrate_from_chessboards, save_calibration

    try:
        columns, rows = (int(v) for v in args.pattern.lower().split("x"))
    except ValueError:
        print(f"drake-eddy calibrate-camera: --pattern must look like 9x6, got {args.pattern!r}", file=sys.stderr)
        return 2
    images = []
    for path in args.images:
        image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if image is None:
            print(f"drake-eddy calibrate-camera: cannot read {path}", file=sys.stderr)
            return 2
        images.append(image)
    try:
        rms, K, dist, size, used = calibrate_from_chessboards(images, (columns, rows), args.square)
    except ValueError as e:
        print(f"drake-eddy calibrate-camera: {e}", file=sys.stderr)
        return 2
    save_calibration(args.out, K, dist, size, rms)
    print(f"calibrated from {used} of {len(images)} images: reprojection RMS {rms:.3f} px, "
          f"fx {K[0, 0]:.2f}, fy {K[1, 1]:.2f}, cx {K[0, 2]:.2f}, cy {K[1, 2]:.2f}; wrote {args.out}")
    return 0


def run_command(args):
    import json

    from drake_eddy.experiment import run_experiment
    from drake_eddy.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario_file, args.scenario_name, args.scenario_text)
    except ScenarioError as e:
        print(f"drake-eddy run: {e}", file=sys.stderr)
        return 2
    if args.realtime_rate is not None:
        if not args.realtime_rate >= 0:
            print(f"drake-eddy run: --realtime_rate must be >= 0, got {args.realtime_rate}", file=sys.stderr)
            return 2
        scenario.simulator.target_realtime_rate = args.realtime_rate
    out = args.out or f"out/{args.scenario_name}"
    meshcat = None
    if not args.no_replay:
        meshcat = make_meshcat()
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}")
    summary = run_experiment(scenario, out, meshcat=meshcat, progress=not args.quiet,
                             operator=args.meshcat and meshcat is not None)
    if args.graphviz:
        import shutil

        shutil.copyfile(f"{out}/diagram.dot", args.graphviz)
    print(json.dumps(summary, indent=2))
    print(f"wrote {out}/")
    if args.meshcat and meshcat is not None:
        try:
            input("Meshcat is serving the scene; press Enter to exit.")
        except EOFError:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
