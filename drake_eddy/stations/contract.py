"""The station contract: the ports every station (simulated or hardware) exports, named once.

The control stack connects to a station only through these names. Sizes are for N coils.

Inputs
- ``coils.dipole_commands`` (5N): per coil [M [A m^2], w_x, w_y, w_z (unit axis, world), f [Hz]].
Outputs
- ``coils.dipoles`` (5N): the realised dipoles, same layout (simulation: CoilArray; rig: coil status).
- ``marker.measurement`` (9), with the ideal sensor: [valid, t_capture, x, y, z, qw, qx, qy, qz], the
  marker pose X_WM in the world (drake_eddy.systems.marker_sensor).
- ``camera.rgb_image`` (ImageRgba8U), with the rendered (or real) camera.

Sim-only ground truth (tests and logs; the control stack never reads them): ``truth.state`` (plant
state), ``truth.body_poses``, ``truth.marker_pose`` (9, noise-free measurement layout at the sensor
rate) and ``truth.wrench`` (6, the eddy-current [tau; f] on the object, world frame, about its centre).
"""

from dataclasses import dataclass

from drake_eddy.systems.coil_array import COMMAND_SIZE
from drake_eddy.systems.marker_sensor import MEASUREMENT_SIZE

DIPOLE_COMMANDS = "coils.dipole_commands"
DIPOLES = "coils.dipoles"
MARKER_MEASUREMENT = "marker.measurement"
CAMERA_IMAGE = "camera.rgb_image"
TRUTH_PREFIX = "truth."


@dataclass(frozen=True)
class PortSpec:
    """A contract port: ``name``, ``direction`` ("input" or "output") and ``size`` (None: abstract)."""
    name: str
    direction: str
    size: int | None


def station_ports(scenario):
    """The contract ports for ``scenario`` (its coil count and sensor kind), truth ports excluded."""
    n = COMMAND_SIZE * len(scenario.rig.coils)
    ports = [PortSpec(DIPOLE_COMMANDS, "input", n), PortSpec(DIPOLES, "output", n)]
    if scenario.sensor.kind == "ideal":
        ports.append(PortSpec(MARKER_MEASUREMENT, "output", MEASUREMENT_SIZE))
    else:
        ports.append(PortSpec(CAMERA_IMAGE, "output", None))
    return ports


def check_station(station, scenario):
    """Raises ValueError unless ``station`` (a Diagram) exports exactly the contract's ports (plus
    ``truth.*`` outputs), with the contract's sizes."""
    expected = {p.name: p for p in station_ports(scenario)}
    actual = {}
    for i in range(station.num_input_ports()):
        port = station.get_input_port(i)
        actual[port.get_name()] = ("input", port)
    for i in range(station.num_output_ports()):
        port = station.get_output_port(i)
        actual[port.get_name()] = ("output", port)
    problems = []
    for name, spec in expected.items():
        if name not in actual:
            problems.append(f"missing {spec.direction} port {name!r}")
            continue
        direction, port = actual[name]
        if direction != spec.direction:
            problems.append(f"port {name!r} is an {direction}, expected an {spec.direction}")
        elif spec.size is not None and port.size() != spec.size:
            problems.append(f"port {name!r} has size {port.size()}, expected {spec.size}")
    for name, (direction, _) in actual.items():
        if name not in expected and not (direction == "output" and name.startswith(TRUTH_PREFIX)):
            problems.append(f"unexpected {direction} port {name!r}")
    if problems:
        raise ValueError("station does not match the contract: " + "; ".join(problems))
