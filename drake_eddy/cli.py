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
                     help="keep Meshcat (localhost) serving after the run, for a live look; the replay is "
                          "written either way")
    run.add_argument("--no_replay", action="store_true", help="do not record replay.html (no Meshcat at all)")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    calibrate = commands.add_parser(
        "calibrate-camera", help="camera intrinsics from chessboard images, written as an OpenCV YAML file")
    calibrate.add_argument("images", nargs="+", help="image files (PNG, JPEG, ...) showing the chessboard")
    calibrate.add_argument("--pattern", default="9x6", help="inner corners, columns x rows (default: %(default)s)")
    calibrate.add_argument("--square", type=float, required=True, help="chessboard square side [m]")
    calibrate.add_argument("--out", default="hardware/calibration/camera.yaml", help="(default: %(default)s)")
    args = parser.parse_args(argv)
    if args.command == "calibrate-camera":
        return calibrate_command(args)
    if args.command == "physics":
        from drake_eddy import physics_report
        physics_report.run(args.out)
    elif args.command == "run":
        return run_command(args)
    return 0


def calibrate_command(args):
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
    out = args.out or f"out/{args.scenario_name}"
    meshcat = None
    if not args.no_replay:
        from pydrake.geometry import Meshcat
        meshcat = Meshcat()
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}")
    summary = run_experiment(scenario, out, meshcat=meshcat, progress=not args.quiet)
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
