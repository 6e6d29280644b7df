"""The rig's configuration (the ``rig`` section of a scenario), without pydrake.

``CoilConfig`` and ``RigConfig`` are the schema of a scenario's ``rig`` section (drake_eddy.scenario
uses them); ``load_rig_config`` reads that section alone with PyYAML, so that the coil driver, the
process next to the amplifiers, gets the same rig as the control stack without loading pydrake.
"""

import math
from dataclasses import dataclass, field
from typing import List, Optional

import yaml

from drake_eddy.config_schema import check_schema, read_yaml, update_dataclass
from drake_eddy.models_path import project_file

DEFAULT_RIG_ID = "drake-eddy-rig"


@dataclass
class CoilConfig:
    """One Omnimagnet: dipole centre ``position`` p_WC [m] (world; the raft floats in the plane z = 0),
    coil-frame orientation ``rpy_deg`` [deg], scalar ``gain`` a of A = a I3 [A m^2/A] and per-coil
    ``current_limit`` [A]. ``gain_matrix``: the calibrated current-to-dipole matrix A (3x3, three rows,
    [A m^2/A], coil frame: m_C = A i; ``drake-eddy calibrate-coils`` writes it); when given it replaces
    a I3 and ``gain`` is unused."""
    position: List[float] = field(default_factory=lambda: [0.0, 0.0, -0.15])
    rpy_deg: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    gain: float = 4.94
    current_limit: float = 15.0
    gain_matrix: Optional[List[List[float]]] = None


def _default_coils():
    return [CoilConfig(position=[sx * 0.10, sy * 0.10, -0.15])
            for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]


@dataclass
class ThermalConfig:
    """The Omnimagnets' thermal model, one first-order model per winding (physics.thermal.ThermalModel).

    All defaults are assumed, not measured (no Omnimagnet thermal data was found): a winding of about
    100 m of 14 AWG copper, 8.3 mOhm/m, gives ``winding_resistance_ohm`` 1.5; about 4 kg of copper per
    winding (385 J/(kg K)) gives ``thermal_capacitance_j_per_k`` 1500; ``thermal_resistance_k_per_w``
    0.4 (free convection from a 15 cm cube, about 10 W/(m^2 K), shared by three windings) gives a time
    constant of 10 minutes. The rig's typical command, 40 A m^2 at a gain of 4.94 A m^2/A (5.7 A rms in
    two windings), then settles 20 K above ambient; full current (15 A amplitude, 10.6 A rms) would
    settle 67 K above it, so hours at full strength derate. ``warning_c`` 70 and ``limit_c`` 90 keep
    the windings far below class-F insulation (155 deg C) and below the epoxy potting's usual ratings;
    ``recovery_c`` 60 is the hysteresis after an over-temperature trip. Measure and replace them."""
    winding_resistance_ohm: float = 1.5
    thermal_resistance_k_per_w: float = 0.4
    thermal_capacitance_j_per_k: float = 1500.0
    ambient_c: float = 25.0
    warning_c: float = 70.0
    limit_c: float = 90.0
    recovery_c: float = 60.0


@dataclass
class ElectricalConfig:
    """The Omnimagnets' windings against the amplifiers' voltage (physics.coils.voltage_limited_current):
    a winding of resistance R and inductance L driven at f needs |V| = |I| sqrt(R^2 + (2 pi f L)^2), so
    with the supply's ``voltage_limit_v`` [V] the current amplitude, and the dipole a coil can realise,
    fall with frequency. ``voltage_limit_v`` None (the default): no voltage limit, R and L unused.
    ``resistance_ohm`` [Ohm] None: ``thermal.winding_resistance_ohm`` (1.5, assumed there).
    ``inductance_h`` 0.05 H is assumed (no Omnimagnet inductance was found): about 1000 turns (the
    number a gain of 4.94 A m^2/A implies for a mean turn area of 5e-3 m^2) over about 0.1 m, mu0 N^2 A
    / l = 63 mH for the air coil, less for the short nested windings. With 24 V, 1.5 Ohm and 50 mH a
    coil carries 6.9 A at 10 Hz (34 A m^2 at 4.94 A m^2/A) and 2.5 A at 30 Hz (12 A m^2).
    ``allocator_uses_limit``: the allocator's m_max is then the smallest strength every coil realises
    at ``freq_hz`` about any axis (rig.allocator_m_max), so it plans with the strength it will get;
    false: it plans with ``m_max`` and the coils saturate."""
    voltage_limit_v: Optional[float] = None
    resistance_ohm: Optional[float] = None
    inductance_h: float = 0.05
    allocator_uses_limit: bool = True


@dataclass
class RigConfig:
    """The Omnimagnets, their limits and how the rig's processes talk.

    ``freq_hz`` is the rotation frequency the controller uses; ``freq_bounds_hz`` [lo, hi] [Hz] is the band
    within which an allocator that chooses frequencies (``controller.allocator: multi_coil``, or
    ``controller.choose_frequency``) may place them (default [8.5, 11.5]: 10 Hz +- 15%; it must lie within
    (0, ``max_freq_hz``]; ``freq_hz`` need not be inside it); ``coil_period`` [s] is how often the rig
    process publishes a command and the simulator's coil stage latches one (the rig's current loop
    runs at ``driver_rate_hz``, but the wrench model is time-averaged, so the simulator latches at the
    control rate). ``rig_id`` names the rig: commands carry it and a driver of another rig rejects
    them. Each command is held for ``command_validity_s`` after its receipt (at least two coil
    periods, so one lost packet does not trip the watchdog); the driver accepts windows up to
    ``max_command_validity_s`` and rejects a command more than ``max_command_age_s`` later than its
    sender's fastest delivery (hardware/lcmtypes/README.md). The rig process reports the coils off once
    the driver's status is older than ``status_timeout_s``. ``network_interface``: the interface the
    driver's LCM multicast group must be routed through ("lo" for rehearsals on one machine; the rig's
    own network otherwise; "" to skip the check). A read-back current above ``current_limit`` x
    ``readback_limit_factor``, or off its command by more than ``readback_tolerance_a`` for longer than
    ``readback_trip_s``, trips the coil. ``thermal``: the windings' thermal model; ``electrical``: their
    resistance and inductance against the amplifiers' voltage limit (off by default)."""
    coils: List[CoilConfig] = field(default_factory=_default_coils)
    m_max: float = 40.0
    freq_hz: float = 10.0
    max_freq_hz: float = 30.0
    freq_bounds_hz: List[float] = field(default_factory=lambda: [8.5, 11.5])
    coil_period: float = 0.05
    current_lag_time_constant: float = 0.0
    rig_id: str = DEFAULT_RIG_ID
    command_validity_s: float = 0.2
    max_command_validity_s: float = 0.5
    max_command_age_s: float = 0.5
    status_timeout_s: float = 0.25
    network_interface: str = "lo"
    driver_rate_hz: float = 1000.0
    status_rate_hz: float = 50.0
    readback_tolerance_a: float = 1.0
    readback_trip_s: float = 0.005
    readback_limit_factor: float = 1.05
    thermal: ThermalConfig = field(default_factory=ThermalConfig)
    electrical: ElectricalConfig = field(default_factory=ElectricalConfig)


class RigConfigError(ValueError):
    """A rig configuration that cannot be loaded or does not make sense; the message names the key."""


def _gain_matrix_problem(rows):
    """Why ``rows`` is not a usable gain matrix (3x3, finite, invertible), or None."""
    import numpy as np

    if len(rows) != 3 or any(len(row) != 3 for row in rows):
        return f"needs 3 rows of 3 numbers [A m^2/A], got {rows!r}"
    if not all(math.isfinite(v) for row in rows for v in row):
        return f"must be finite, got {rows!r}"
    singular = np.linalg.svd(np.array(rows, dtype=float), compute_uv=False)
    if not singular[-1] > 1e-9 * singular[0]:
        return f"must be invertible (singular values {singular.tolist()}), got {rows!r}"
    return None


def rig_problems(rig):
    """The semantic problems (list of strings, dotted keys) of a RigConfig."""
    problems = []
    for name in ("m_max", "freq_hz", "coil_period", "max_freq_hz", "command_validity_s", "max_command_validity_s",
                 "max_command_age_s", "status_timeout_s", "driver_rate_hz", "status_rate_hz", "readback_tolerance_a",
                 "readback_trip_s", "readback_limit_factor"):
        value = getattr(rig, name)
        if not (math.isfinite(value) and value > 0):
            problems.append(f"rig.{name}: must be finite and > 0, got {value!r}")
    if not problems:
        if rig.command_validity_s < 2 * rig.coil_period:
            problems.append(f"rig.command_validity_s: {rig.command_validity_s:g} s is less than two coil periods "
                            f"({2 * rig.coil_period:g} s): one lost command would trip the driver's watchdog")
        if rig.command_validity_s > rig.max_command_validity_s:
            problems.append(f"rig.command_validity_s: {rig.command_validity_s:g} s is longer than the driver accepts "
                            f"(rig.max_command_validity_s {rig.max_command_validity_s:g} s): every command would be "
                            "rejected; lower the coil period or the validity")
        if rig.freq_hz > rig.max_freq_hz:
            problems.append(f"rig.freq_hz: {rig.freq_hz:g} Hz is above rig.max_freq_hz {rig.max_freq_hz:g} Hz")
        band = rig.freq_bounds_hz
        if not (len(band) == 2 and all(math.isfinite(f) for f in band) and 0 < band[0] <= band[1] <= rig.max_freq_hz):
            problems.append(f"rig.freq_bounds_hz: needs [lo, hi] with 0 < lo <= hi <= rig.max_freq_hz "
                            f"({rig.max_freq_hz:g} Hz), got {band!r}")
    if not rig.rig_id:
        problems.append("rig.rig_id: must name the rig")
    t = rig.thermal
    if not all(math.isfinite(v) and v > 0 for v in (t.winding_resistance_ohm, t.thermal_resistance_k_per_w,
                                                      t.thermal_capacitance_j_per_k)):
        problems.append("rig.thermal: winding_resistance_ohm, thermal_resistance_k_per_w and "
                        "thermal_capacitance_j_per_k must be finite and > 0")
    if not (t.ambient_c < t.recovery_c < t.warning_c < t.limit_c):
        problems.append("rig.thermal: temperatures must satisfy ambient_c < recovery_c < warning_c < limit_c, got "
                        f"{t.ambient_c:g}, {t.recovery_c:g}, {t.warning_c:g}, {t.limit_c:g}")
    e = rig.electrical
    if e.voltage_limit_v is not None and not (math.isfinite(e.voltage_limit_v) and e.voltage_limit_v > 0):
        problems.append(f"rig.electrical.voltage_limit_v: must be finite and > 0 (or null: none), got "
                        f"{e.voltage_limit_v!r}")
    if e.resistance_ohm is not None and not (math.isfinite(e.resistance_ohm) and e.resistance_ohm >= 0):
        problems.append(f"rig.electrical.resistance_ohm: must be finite and >= 0, got {e.resistance_ohm!r}")
    if not (math.isfinite(e.inductance_h) and e.inductance_h >= 0):
        problems.append(f"rig.electrical.inductance_h: must be finite and >= 0, got {e.inductance_h!r}")
    if not rig.coils:
        problems.append("rig.coils: needs at least one coil")
    for i, coil in enumerate(rig.coils):
        if len(coil.position) != 3 or len(coil.rpy_deg) != 3:
            problems.append(f"rig.coils[{i}]: position and rpy_deg need 3 numbers each")
        for name in ("gain", "current_limit"):
            value = getattr(coil, name)
            if not (math.isfinite(value) and value > 0):
                problems.append(f"rig.coils[{i}].{name}: must be finite and > 0, got {value!r}")
        if coil.gain_matrix is not None:
            problem = _gain_matrix_problem(coil.gain_matrix)
            if problem:
                problems.append(f"rig.coils[{i}].gain_matrix: {problem}")
    return problems


def thermal_model(rig):
    """The physics.thermal.ThermalModel of a RigConfig."""
    from drake_eddy.physics.thermal import ThermalModel

    return ThermalModel(**vars(rig.thermal))


def load_rig_config(filename=None, scenario_name=None, scenario_text=None):
    """The RigConfig of scenario ``scenario_name`` in ``filename`` with the YAML ``scenario_text`` on top
    (as drake_eddy.scenario.load_scenario gives it, without pydrake). Other sections are ignored here
    (the scenario loader checks them). Raises RigConfigError naming the key, the scenario and the file."""
    rig = RigConfig()
    where = "defaults"
    sources = []
    if filename is not None:
        where = f"{filename}, scenario {scenario_name!r}"
        try:
            raw = read_yaml(project_file(filename).read_text())
        except (OSError, yaml.YAMLError) as e:
            raise RigConfigError(f"{filename}: cannot read the scenario file: {e}") from e
        if not isinstance(raw, dict) or scenario_name not in raw:
            names = sorted(raw) if isinstance(raw, dict) else []
            raise RigConfigError(f"{filename}: no scenario named {scenario_name!r} (there are: {', '.join(names)})")
        sources.append((raw[scenario_name], where))
    if scenario_text:
        where = f"{where} + --scenario_text"
        try:
            sources.append((read_yaml(scenario_text), where))
        except yaml.YAMLError as e:
            raise RigConfigError(f"{where}: not valid YAML: {e}") from e
    for raw, source in sources:
        section = (raw or {}).get("rig") if isinstance(raw, dict) else None
        if section is None:
            continue
        errors = []
        check_schema(section, RigConfig, "rig", errors)
        if errors:
            raise RigConfigError(f"{source}:\n  " + "\n  ".join(errors))
        rig = update_dataclass(rig, section)
    problems = rig_problems(rig)
    if problems:
        raise RigConfigError(f"{where}:\n  " + "\n  ".join(problems))
    return rig
