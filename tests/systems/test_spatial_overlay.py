"""SpatialOverlay: contract, the reference ghost and the angular-velocity arrow where the inputs say, their
animation in a recording (read back through Meshcat's packed messages, as tests/systems/
test_coil_overlay.py does), and the free-variant experiment drawing them."""

import html
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_eddy.meshcat_view import MICROGRAVITY_VIEW_LEGEND, RIG_VIEW_LEGEND
from drake_eddy.physics.geometry import quaternion_of_matrix, rpy_matrix
from drake_eddy.signals import make_free_state
from drake_eddy.systems.spatial_overlay import SpatialOverlay


def _helpers():
    path = Path(__file__).resolve().parent / "test_coil_overlay.py"
    spec = importlib.util.spec_from_file_location("meshcat_overlay_helpers", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


H = _helpers()
R_REF = rpy_matrix([0.3, -0.2, 0.9])
REFERENCE = make_free_state([0.01, -0.02, 0.005], quaternion_of_matrix(R_REF), np.zeros(3), np.zeros(3))
W = np.array([0.0, 0.3, 0.4])  # 0.5 rad/s
ESTIMATE = make_free_state([0.012, -0.018, 0.004], [1, 0, 0, 0], W, np.zeros(3))


def fixed(overlay, reference=REFERENCE, estimate=ESTIMATE):
    context = overlay.CreateDefaultContext()
    overlay.GetInputPort("reference").FixValue(context, reference)
    overlay.GetInputPort("estimated_state").FixValue(context, estimate)
    return context


def test_contract(meshcat):
    overlay = SpatialOverlay(meshcat, path_prefix="/spatial_contract")
    assert [overlay.get_input_port(i).get_name() for i in range(2)] == ["reference", "estimated_state"]
    assert [overlay.get_input_port(i).size() for i in range(2)] == [13, 13] and overlay.num_output_ports() == 0


def test_ghost_at_the_reference_and_arrow_along_the_spin(meshcat):
    overlay = SpatialOverlay(meshcat, ghost_radius=0.02, path_prefix="/spatial_draw", rate_scale=0.2)
    Simulator(overlay, fixed(overlay)).AdvanceTo(0.15)
    X = H.transform(meshcat, overlay.reference_path())
    np.testing.assert_allclose(X[:3, :3], R_REF, atol=1e-12)
    np.testing.assert_allclose(X[:3, 3], REFERENCE[:3], atol=1e-12)
    for part in ("ghost", "axis_x", "axis_y", "axis_z"):
        assert meshcat.HasPath(f"{overlay.reference_path()}/{part}")
    # The x axis' cylinder lies along the ghost frame's x, from its centre out to 1.6 r.
    np.testing.assert_allclose(H.transform(meshcat, f"{overlay.reference_path()}/axis_x")[:3, 3], [0.016, 0, 0])
    A = H.transform(meshcat, overlay.rate_path())
    np.testing.assert_allclose(A[:3, 3], ESTIMATE[:3], atol=1e-12)
    np.testing.assert_allclose(A[:3, 2], W / np.linalg.norm(W), atol=1e-12)
    arrow = f"{overlay.rate_path()}/arrow"
    assert H.prop(meshcat, arrow, "visible") is True
    np.testing.assert_allclose(H.prop(meshcat, arrow, "scale"), [1, 1, 0.2 * 0.5 / SpatialOverlay.ARROW_LENGTH])


def test_no_spin_or_no_reference_is_hidden(meshcat):
    overlay = SpatialOverlay(meshcat, path_prefix="/spatial_hidden")
    still = make_free_state([0, 0, 0], [1, 0, 0, 0], np.zeros(3), np.zeros(3))
    Simulator(overlay, fixed(overlay, reference=np.full(13, np.nan), estimate=still)).AdvanceTo(0.05)
    assert H.prop(meshcat, overlay.reference_path(), "visible") is False
    assert H.prop(meshcat, f"{overlay.rate_path()}/arrow", "visible") is False


def test_recorded_as_an_animation(meshcat):
    overlay = SpatialOverlay(meshcat, path_prefix="/spatial_rec")
    context = fixed(overlay)
    simulator = Simulator(overlay, context)
    meshcat.StartRecording()
    try:
        simulator.AdvanceTo(0.15)
        moved = REFERENCE.copy()
        moved[:3] += [0.0, 0.0, 0.01]
        overlay.GetInputPort("reference").FixValue(context, moved)
        simulator.AdvanceTo(0.35)
    finally:
        meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    meshcat.DeleteRecording()
    (animation,) = [c for c in H.html_commands(html) if c["type"] == "set_animation"]
    tracks = {(a["path"], track["name"]): track for a in animation["animations"] for track in a["clip"]["tracks"]}
    keys = tracks[(overlay.reference_path(), ".position")]["keys"]
    heights = [key["value"][2] for key in sorted(keys, key=lambda key: key["time"])]
    assert heights[0] == pytest.approx(REFERENCE[2]) and heights[-1] == pytest.approx(REFERENCE[2] + 0.01)
    assert (f"{overlay.rate_path()}/arrow", ".scale") in tracks and (overlay.rate_path(), ".quaternion") in tracks


def test_the_free_experiment_draws_the_ghost(meshcat, tmp_path):
    from drake_eddy.experiment import run_experiment
    from drake_eddy.scenario import load_scenario

    scenario = load_scenario("diagrams/microgravity.yaml", "MicrogravityDetumble", "duration: 1.0")
    run_experiment(scenario, tmp_path, meshcat=meshcat, progress=False)
    assert meshcat.HasPath("/drake_eddy/free/reference/ghost") and meshcat.HasPath("/drake_eddy/coils/coil_3")
    replay = (tmp_path / "replay.html").read_text()
    assert all(html.escape(line) in replay for line in MICROGRAVITY_VIEW_LEGEND)  # the legend of what is drawn
    assert html.escape(RIG_VIEW_LEGEND[0]) not in replay
    commands = H.html_commands(replay)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    paths = {a["path"] for a in animation["animations"]}
    assert {"/drake_eddy/free/reference", "/drake_eddy/free/angular_velocity"} <= paths
