"""The rig section read without pydrake (rig_config.load_rig_config) is the one the scenario loader
gives, for every scenario in diagrams/ and with --scenario_text on top; bad rig keys are named."""

import pytest

from drake_eddy.rig_config import RigConfigError, load_rig_config
from drake_eddy.scenario import ScenarioError, load_scenario, scenario_names


def all_scenarios(diagrams):
    return [(path, name) for path in sorted(diagrams.glob("*.yaml")) for name in scenario_names(path)]


def test_every_scenario_has_the_same_rig_both_ways(diagrams):
    cases = all_scenarios(diagrams)
    assert len(cases) > 10
    for path, name in cases:
        assert load_rig_config(path, name) == load_scenario(path, name).rig, name


@pytest.mark.parametrize("text", [
    "rig: {m_max: 30.0}",  # a field: the coils stay
    "rig: {coils: [{gain: 3.0}, {position: [0.2, 0, -0.1], rpy_deg: [0, 90, 0]}]}",  # a list: replaced, items default
    "rig: {coil_period: 0.02, freq_hz: 12}",  # an int for a float
    "duration: 5.0",  # no rig section: unchanged
])
def test_scenario_text_applies_the_same_way(diagrams, text):
    path = diagrams / "rig.yaml"
    rig = load_rig_config(path, "Rig", text)
    assert rig == load_scenario(path, "Rig", text).rig
    if "m_max" in text:
        assert rig.m_max == 30.0 and len(rig.coils) == 4
    if "gain: 3.0" in text:
        assert len(rig.coils) == 2 and rig.coils[0].gain == 3.0 and rig.coils[0].position == [0.0, 0.0, -0.15]
    if "freq_hz: 12" in text:
        assert isinstance(rig.freq_hz, float) and rig.freq_hz == 12.0


@pytest.mark.parametrize("text, message", [
    ("rig: {m_maxx: 3}", "rig.m_maxx: unknown key"),
    ("rig: {m_max: fast}", "rig.m_max: expected a number"),
    ("rig: {coil_period: -1.0}", "rig.coil_period: must be finite and > 0"),
    ("rig: {coils: [{position: [0, 0]}]}", "rig.coils[0]: position and rpy_deg need 3 numbers"),
    ("rig: {coils: []}", "rig.coils: needs at least one coil"),
    ("rig: {freq_bounds_hz: [11.5, 8.5]}", "rig.freq_bounds_hz: needs [lo, hi]"),
    ("rig: {freq_bounds_hz: [0.0, 8.5]}", "rig.freq_bounds_hz: needs [lo, hi]"),
    ("rig: {freq_bounds_hz: [8.5, 31.0]}", "rig.freq_bounds_hz: needs [lo, hi] with 0 < lo <= hi <= rig.max_freq_hz"),
    ("rig: {freq_bounds_hz: [10.0]}", "rig.freq_bounds_hz: needs [lo, hi]"),
])
def test_bad_rig_keys_are_named_by_both_loaders(diagrams, text, message):
    path = diagrams / "rig.yaml"
    with pytest.raises(RigConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_rig_config(path, "Rig", text)
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(path, "Rig", text)


def test_missing_scenario_and_file_are_clear(diagrams, tmp_path):
    with pytest.raises(RigConfigError, match="no scenario named 'Nope'"):
        load_rig_config(diagrams / "rig.yaml", "Nope")
    with pytest.raises(RigConfigError, match="cannot read"):
        load_rig_config(tmp_path / "missing.yaml", "Rig")
