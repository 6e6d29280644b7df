"""Performance benchmark (`make bench`, issue 17): each target measured as a ratio in the same run.

1. SquareCopper (1200 s, ideal sensor) against a bare MultibodyPlant (the same raft plant, the same time
   step, no forces) for the same simulated time: wall-time ratio, target <= 70x; and where the time goes
   (``profile_callbacks``: each Python callback's cost per call and calls per simulated second, and what
   is left for Drake and the plant). Also the allocator's in-loop median solve time (target <= 1 ms;
   its ratio to SLSQP and its optimality are in bench_allocator.py).
2. The rendered-camera closed loop (SquareCopperCamera): its realtime factor (target >= 1.3x) and what
   each frame costs (the render, the ArUco estimator, the other systems, the rest).
3. The rig loop's control stack per camera frame (ArUco, smoother, controller, allocator, adaptive
   estimator): its compute per frame, p50 and p99 (target p99 <= 10 ms).
4. A sweep on a Dask LocalCluster with two workers against one (target >= 1.8x), the trials still
   streaming to the CSV as they finish.

The machine has 2 cores shared with others, so wall times are noisy: every target is a ratio of two
measurements taken in the same run, alternated where that is cheap. Results go to out/bench/performance.json.
"""

import contextlib
import importlib
import inspect
import json
import os
import pkgutil
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

import drake_eddy.systems
from drake_eddy.experiment import BuildExperiment
from drake_eddy.scenario import load_scenario
from drake_eddy.signals import AllocationInfo
from drake_eddy.stations.raft_plant import AddRaftPlant
from drake_eddy.stations.sim_station import plant_time_step, set_initial_velocity

SQUARE = "diagrams/square.yaml"
# Issue 17's targets; each test fails when its measured ratio misses its target (run on an otherwise idle
# machine: the Dask ratio needs both cores).
MAX_PLANT_RATIO = 70.0
MAX_ALLOCATOR_MEDIAN_S = 1e-3
MIN_CAMERA_REALTIME = 1.3
MAX_RIG_LOOP_P99_MS = 10.0
MIN_DASK_SPEEDUP = 1.8
OUT = Path("out/bench")
RESULTS = {}


def save(key, value):
    RESULTS[key] = value
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "performance.json").write_text(json.dumps(RESULTS, indent=2))


def bare_plant_wall(scenario, duration):
    """Wall time [s] of the scenario's raft plant alone (same model and time step, no applied forces)
    simulated for ``duration`` s."""
    builder = DiagramBuilder()
    AddRaftPlant(builder, scenario, time_step=plant_time_step(scenario))
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start


def closed_loop(scenario, duration=None, warm=0.0):
    """(wall time [s] of AdvanceTo from ``warm`` to ``duration`` (default: the scenario's), the Experiment,
    the Simulator). The build and the first ``warm`` s (numba's cache load) are not timed."""
    duration = scenario.duration if duration is None else duration
    experiment = BuildExperiment(scenario)
    simulator = Simulator(experiment.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    set_initial_velocity(experiment.sim_station, simulator.get_mutable_context(), scenario)
    simulator.Initialize()
    if warm > 0:
        simulator.AdvanceTo(warm)
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start, experiment, simulator


def leaf_system_classes():
    """Every LeafSystem class of drake_eddy.systems."""
    classes = []
    for module_info in pkgutil.iter_modules(drake_eddy.systems.__path__):
        module = importlib.import_module(f"drake_eddy.systems.{module_info.name}")
        classes += [c for _, c in inspect.getmembers(module, inspect.isclass)
                    if issubclass(c, LeafSystem) and c.__module__ == module.__name__]
    return classes


@contextlib.contextmanager
def profile_callbacks(classes=None, cpu=False):
    """Times every private method of ``classes`` (by default every LeafSystem of drake_eddy.systems: the
    callbacks Drake calls and their helpers) while active: yields ``calls``, a dict "Class.method" -> list
    of (context time [s] or None, exclusive duration [s]: without the timed methods it called, directly or
    through an Eval), in wall time, or with ``cpu`` in this thread's CPU time (what the machine's other
    load does not add). Systems must be built inside the block (Drake keeps the bound methods it was given)."""
    clock = time.thread_time if cpu else time.perf_counter
    calls = defaultdict(list)
    children = []  # per active call: the time spent in timed calls below it
    originals = []

    def timed(key, function):
        def wrapper(self, *args, **kwargs):
            children.append(0.0)
            start = clock()
            try:
                return function(self, *args, **kwargs)
            finally:
                elapsed = clock() - start
                below = children.pop()
                if children:
                    children[-1] += elapsed
                t = args[0].get_time() if args and hasattr(args[0], "get_time") else None
                calls[key].append((t, elapsed - below))
        return wrapper

    for cls in classes or leaf_system_classes():
        for name, function in list(vars(cls).items()):
            if inspect.isfunction(function) and name.startswith("_") and not name.startswith("__"):
                originals.append((cls, name, function))
                setattr(cls, name, timed(f"{cls.__name__}.{name}", function))
    try:
        yield calls
    finally:
        for cls, name, function in originals:
            setattr(cls, name, function)


def callback_table(calls, sim_seconds, wall):
    """Rows (callback, calls per simulated second, cost per call [us], cost per simulated second [ms],
    share of the wall time), most expensive first, and the rest (Drake, the plant, the loggers)."""
    rows = []
    for key, samples in calls.items():
        durations = np.array([d for _, d in samples])
        rows.append((key, len(durations) / sim_seconds, 1e6 * durations.mean(), 1e3 * durations.sum() / sim_seconds,
                     durations.sum() / wall))
    rows.sort(key=lambda row: -row[3])
    python = sum(row[3] for row in rows) * sim_seconds / 1e3
    return rows, {"python_callbacks_s": python, "rest_s": wall - python}


def print_table(title, rows, rest, sim_seconds, wall):
    print(f"\n{title}: {sim_seconds:.0f} s simulated in {wall:.2f} s wall")
    print(f"  {'callback':<44s} {'calls/sim s':>11s} {'us/call':>9s} {'ms/sim s':>9s} {'share':>6s}")
    for key, rate, per_call, per_second, share in rows:
        if per_second >= 0.05:
            print(f"  {key:<44s} {rate:11.1f} {per_call:9.1f} {per_second:9.2f} {share:6.1%}")
    python = rest["python_callbacks_s"]
    print(f"  {'Python callbacks, total':<44s} {'':>11s} {'':>9s} {1e3 * python / sim_seconds:9.2f} "
          f"{python / wall:6.1%}")
    print(f"  {'the rest: Drake (plant, events, loggers)':<44s} {'':>11s} {'':>9s} "
          f"{1e3 * rest['rest_s'] / sim_seconds:9.2f} {rest['rest_s'] / wall:6.1%}")


def test_square_copper_against_the_bare_plant():
    scenario = load_scenario(SQUARE, "SquareCopper")
    duration = scenario.duration
    bare = [bare_plant_wall(scenario, duration)]
    wall, experiment, simulator = closed_loop(scenario)
    bare.append(bare_plant_wall(scenario, duration))
    bare_wall = float(np.median(bare))
    info = experiment.loggers["allocation_info"].FindLog(simulator.get_context()).data().T
    solved = info[:, AllocationInfo.index("coil")] >= 0
    solve_times = info[solved, AllocationInfo.index("solve_time")]
    result = {"sim_time_s": duration, "closed_loop_wall_s": wall, "bare_plant_wall_s": bare, "ratio": wall / bare_wall,
              "realtime_factor": duration / wall, "steps": simulator.get_num_steps_taken(),
              "allocator_in_loop_median_s": float(np.median(solve_times)),
              "allocator_in_loop_p90_s": float(np.percentile(solve_times, 90))}
    print(f"\nSquareCopper {duration:.0f} s, ideal sensor: {wall:.1f} s wall ({duration / wall:.0f}x realtime); bare "
          f"plant, same time step: {', '.join(f'{b:.3f}' for b in bare)} s; ratio {result['ratio']:.0f}x "
          f"(target <= 70x)")
    print(f"  allocator in the loop: median solve {1e3 * result['allocator_in_loop_median_s']:.3f} ms, p90 "
          f"{1e3 * result['allocator_in_loop_p90_s']:.3f} ms over {solved.sum()} logged steps (target: median <= 1 ms)")
    # Where the time goes: the first 200 s again, every Python callback timed (which slows the run a little).
    profiled = 200.0
    with profile_callbacks() as calls:
        scenario_short = load_scenario(SQUARE, "SquareCopper", f"duration: {profiled}")
        short_wall, _, _ = closed_loop(scenario_short, warm=1.0)
    rows, rest = callback_table(calls, profiled - 1.0, short_wall)
    print_table("where the time goes (SquareCopper, first 200 s, callbacks timed)", rows, rest, profiled - 1.0,
                short_wall)
    result["callbacks"] = [dict(zip(("callback", "calls_per_sim_s", "us_per_call", "ms_per_sim_s", "share"), row))
                           for row in rows]
    result["profiled"] = {"sim_s": profiled - 1.0, "wall_s": short_wall, **rest}
    save("square_copper", result)
    assert result["ratio"] <= MAX_PLANT_RATIO
    assert result["allocator_in_loop_median_s"] <= MAX_ALLOCATOR_MEDIAN_S


def find_system(diagram, name):
    """The subsystem named ``name`` anywhere in ``diagram`` (None if there is none)."""
    for system in diagram.GetSystems():
        if system.get_name() == name:
            return system
        if hasattr(system, "GetSystems"):
            found = find_system(system, name)
            if found is not None:
                return found
    return None


def render_time(experiment, simulator, frames=30):
    """Wall time [s] per colour image of the station's camera, rendered ``frames`` times on a copy of the
    simulator's context with the raft nudged between renders (so that none is a cached image)."""
    context = simulator.get_context().Clone()
    camera = find_system(experiment.diagram, "camera")
    plant = experiment.sim_station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    camera_context = camera.GetMyContextFromRoot(context)
    q = plant.GetPositions(plant_context)
    port = camera.color_image_output_port()
    port.Eval(camera_context)
    start = time.perf_counter()
    for _ in range(frames):
        q[0] += 1e-6
        plant.SetPositions(plant_context, q)
        port.Eval(camera_context)
    return (time.perf_counter() - start) / frames


def test_rendered_camera_closed_loop():
    """SquareCopperCamera's first 30 s: the realtime factor, then (a second run, callbacks timed) what
    each of the 30 frames per second costs: the render (timed alone on the same scene), the ArUco
    estimator, the other Python systems and the rest (Drake, the plant, copying the image)."""
    duration, warm = 30.0, 1.0
    scenario = load_scenario(SQUARE, "SquareCopperCamera", f"duration: {duration}")
    fps = scenario.sensor.camera.fps
    wall, experiment, simulator = closed_loop(scenario, warm=warm)
    sim_seconds = duration - warm
    render = render_time(experiment, simulator)
    with profile_callbacks() as calls:
        profiled_wall, _, _ = closed_loop(load_scenario(SQUARE, "SquareCopperCamera", f"duration: {duration}"),
                                          warm=warm)
    frames = sim_seconds * fps
    aruco = sum(d for key, samples in calls.items() if key.startswith("ArucoEstimator") for _, d in samples) / frames
    python = sum(d for samples in calls.values() for _, d in samples) / frames
    per_frame = profiled_wall / frames
    result = {"sim_s": sim_seconds, "wall_s": wall, "realtime_factor": sim_seconds / wall,
              "per_frame_ms": {"total": 1e3 * per_frame, "render": 1e3 * render, "aruco_estimator": 1e3 * aruco,
                               "other_python_systems": 1e3 * (python - aruco),
                               "rest": 1e3 * (per_frame - render - python)},
              "profiled_wall_s": profiled_wall}
    costs = result["per_frame_ms"]
    print(f"\nrendered camera closed loop (SquareCopperCamera, 640x480 at {fps:g} fps): {sim_seconds:.0f} s in "
          f"{wall:.1f} s wall, {result['realtime_factor']:.2f}x realtime (target >= 1.3x)")
    print(f"  per frame (a second run with the callbacks timed, {1e3 * per_frame:.1f} ms a frame): render "
          f"{costs['render']:.1f} ms, ArUco estimator {costs['aruco_estimator']:.1f} ms, other Python systems "
          f"{costs['other_python_systems']:.1f} ms, rest (Drake, plant, image copies) {costs['rest']:.1f} ms")
    save("rendered_camera", result)
    assert result["realtime_factor"] >= MIN_CAMERA_REALTIME


STACK = ("ArucoEstimator", "PoseSmoother", "WrenchController", "Allocator", "AdaptiveEstimator", "CommandGate")
ADAPTIVE = ("controller: {period: 0.2, allocator: continuous, radius: 0.02, conductivity: 5.8e7, "
            "adaptive: {method: gauss_newton, loss: acceleration, window: 25, estimate_conductivity: false}}")


def per_frame(calls, fps, start):
    """(compute per frame [s] (frames,), per system {name: {frame: [s]}}) of the timed ``calls`` from
    ``start`` [s] on: every callback at context time t counts for frame floor(t fps)."""
    frames = defaultdict(float)
    parts = defaultdict(lambda: defaultdict(float))
    for key, samples in calls.items():
        for t, d in samples:
            if t is not None and t >= start:
                k = int(np.floor(t * fps + 1e-9))
                frames[k] += d
                parts[key.split(".")[0]][k] += d
    return np.array(list(frames.values())), parts


def test_rig_loop_compute_per_camera_frame():
    """The control stack of the rig with a camera (ArucoEstimator, PoseSmoother, WrenchController,
    Allocator, AdaptiveEstimator, the operator's gate) in the closed loop on rendered frames: its compute
    in each frame period (the CPU time of all its callbacks: on a shared machine the wall time adds waits
    for a core), p50 and p99 over the frames after the estimator's first step (its windows fill in
    18 s); then the same in wall time, for the record."""
    duration = 40.0
    result = {}
    for cpu in (True, False):
        scenario = load_scenario(SQUARE, "SquareCopperCamera", f"duration: {duration}\n{ADAPTIVE}")
        fps = scenario.sensor.camera.fps
        classes = [c for c in leaf_system_classes() if c.__name__ in STACK]
        with profile_callbacks(classes, cpu=cpu) as calls:
            closed_loop(scenario, warm=1.0)
        steps = [t for t, _ in calls.get("AdaptiveEstimator._step", [])]
        frames, parts = per_frame(calls, fps, max(min(steps) if steps else 0.0, 1.0))
        result["cpu" if cpu else "wall"] = {
            "frames": len(frames), "p50_ms": 1e3 * float(np.percentile(frames, 50)),
            "p99_ms": 1e3 * float(np.percentile(frames, 99)), "max_ms": 1e3 * float(frames.max()),
            "per_system_mean_per_frame_ms": {name: 1e3 * float(sum(v.values())) / len(frames)
                                             for name, v in parts.items()},
            "per_system_p99_ms": {name: 1e3 * float(np.percentile(list(v.values()), 99))
                                  for name, v in parts.items()}}
    cpu, wall = result["cpu"], result["wall"]
    print(f"\nrig loop, control stack per camera frame (SquareCopperCamera with adaptive estimation, {cpu['frames']} "
          f"frames): compute (CPU) p50 {cpu['p50_ms']:.2f} ms, p99 {cpu['p99_ms']:.2f} ms (target <= 10 ms), max "
          f"{cpu['max_ms']:.2f} ms; wall time p50 {wall['p50_ms']:.2f} ms, p99 {wall['p99_ms']:.2f} ms "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    for name in STACK:
        if name in cpu["per_system_mean_per_frame_ms"]:
            print(f"  {name:<20s} CPU mean {cpu['per_system_mean_per_frame_ms'][name]:6.2f} ms a frame, p99 of the "
                  f"frames it runs in {cpu['per_system_p99_ms'][name]:6.2f} ms")
    save("rig_loop", result)
    assert cpu["frames"] > 0 and cpu["p99_ms"] <= MAX_RIG_LOOP_P99_MS


def watch_rows(path, stop, seen):
    """Appends (time, data rows in ``path``) whenever the count changes, until ``stop`` is set."""
    last = -1
    while not stop.is_set():
        try:
            rows = max(0, len(path.read_text().splitlines()) - 1)
        except OSError:
            rows = 0
        if rows != last:
            seen.append((time.perf_counter(), rows))
            last = rows
        time.sleep(0.05)


def warm_worker():
    """Imports and a 1 s closed loop in a Dask worker (pydrake, numba's cached kernels): the one-off costs
    of a fresh process, paid before the sweep is timed."""
    closed_loop(load_scenario(SQUARE, "SquareCopper", "duration: 1.0"))
    return True


def test_dask_sweep_two_workers_against_one(tmp_path):
    """The same four trials (SquareCopper, 200 s, seeds 0-3) on a Dask LocalCluster with one worker and
    with two, alternated (1, 2, 1, 2: the machine's load drifts), each cluster started and its workers
    warmed (``warm_worker``) before run_sweep is timed: the ratio of the mean wall times (target >= 1.8x),
    and the rows arriving in results.csv as the trials finish (polled every 50 ms)."""
    from dask.distributed import Client, LocalCluster

    from drake_eddy.sweep import grid, run_sweep

    trials = grid(SQUARE, ["SquareCopper"], range(4), "duration: 200.0")
    runs = []
    for k, workers in enumerate((1, 2, 1, 2)):
        out = tmp_path / f"run{k}_workers{workers}"
        out.mkdir()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True) as cluster, \
                Client(cluster) as client:
            client.run(warm_worker)
            stop, seen = threading.Event(), []
            watcher = threading.Thread(target=watch_rows, args=(out / "results.csv", stop, seen), daemon=True)
            watcher.start()
            start = time.perf_counter()
            rows = run_sweep(trials, out, workers=workers, dask_address=cluster.scheduler_address, progress=False)
            wall = time.perf_counter() - start
            stop.set()
            watcher.join()
        assert all(row["status"] == "ok" for row in rows) and len(rows) == len(trials)
        arrivals = [t - start for t, count in seen if count > 0]
        runs.append({"workers": workers, "wall_s": wall, "row_arrivals_s": arrivals,
                     "trial_wall_s": [float(row["wall_time_s"]) for row in rows]})
    one = float(np.mean([r["wall_s"] for r in runs if r["workers"] == 1]))
    two = float(np.mean([r["wall_s"] for r in runs if r["workers"] == 2]))
    result = {"runs": runs, "one_worker_mean_s": one, "two_workers_mean_s": two, "speedup": one / two}
    last = runs[-1]
    walls = {n: ", ".join(f"{r['wall_s']:.1f}" for r in runs if r["workers"] == n) for n in (1, 2)}
    arrivals = ", ".join(f"{t:.1f}" for t in last["row_arrivals_s"])
    print(f"\nsweep of {len(trials)} trials on a Dask LocalCluster (workers warmed): one worker {walls[1]} s, "
          f"two workers {walls[2]} s: {result['speedup']:.2f}x (target >= 1.8x); rows reached the CSV at "
          f"{arrivals} s of {last['wall_s']:.1f} s (two workers)")
    save("dask_sweep", result)
    assert result["speedup"] >= MIN_DASK_SPEEDUP
    assert min(last["row_arrivals_s"]) < 0.75 * last["wall_s"]  # rows stream in as trials finish
