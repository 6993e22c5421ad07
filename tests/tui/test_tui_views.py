"""The live view's two pictures never fail, whatever the numbers: a drawing error would take
the whole app down with it."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kiosk_mocap.skeleton import JOINT_COUNT
from kiosk_mocap.tui.cells import VT
from kiosk_mocap.tui.model import LiveState
from kiosk_mocap.tui.orbit import Orbit
from kiosk_mocap.tui.palette import Code
from kiosk_mocap.tui.widgets.live import SKELETON, SPHERES, draw_live, draw_pose

anything = st.floats(allow_nan=True, allow_infinity=True, width=32)
points = arrays(np.float64, (JOINT_COUNT, 2), elements=anything)
positions = arrays(np.float64, (JOINT_COUNT, 3), elements=anything)
states = arrays(np.uint8, (JOINT_COUNT,), elements=st.integers(0, 2))
sizes = st.tuples(st.integers(1, 200), st.integers(1, 60))


@settings(max_examples=60, deadline=None)
@given(points, states, sizes, st.sampled_from([SKELETON, SPHERES]), st.booleans(),
       st.integers(1, 90), st.integers(1, 90), st.booleans())
def test_any_live_state_draws_within_its_grid(px, joint_states, size, style, plain, w, h, lost):
    silhouette = np.random.default_rng(w * h).random((h, w)) < 0.3
    state = LiveState(state="ready", joints_px=px, joint_states=joint_states, silhouette=silhouette,
                      person_lost=lost)
    canvas = draw_live(state, *size, style, plain, VT)
    assert canvas.cols <= size[0] and canvas.rows_count <= size[1]
    assert len(canvas.rows(plain)) == canvas.rows_count


@settings(max_examples=60, deadline=None)
@given(positions, states, sizes, st.sampled_from([SKELETON, SPHERES]), st.booleans(),
       st.floats(-720, 720), st.floats(-90, 90), st.floats(0.01, 100))
def test_any_pose_draws_from_any_orbit(pose, joint_states, size, style, plain, yaw, pitch, distance):
    view = Orbit().turned(yaw, pitch).zoomed(distance / 3.0)
    canvas = draw_pose(pose, joint_states, np.array([0.0, 0.0, 2.5]), -1.0, view, *size, style, plain)
    assert canvas.pixels.shape == (2 * size[1], size[0])
    rows = canvas.rows(plain)
    assert all(sum(len(text) for text, _, _ in row) == size[0] for row in rows)


def test_a_lost_person_changes_colour_as_in_the_thesis():
    silhouette = np.ones((6, 8), bool)
    seen = draw_live(LiveState(state="ready", silhouette=silhouette), 8, 3)
    lost = draw_live(LiveState(state="ready", silhouette=silhouette, person_lost=True), 8, 3)
    other = draw_live(LiveState(state="ready", silhouette=silhouette, person_switched=True), 8, 3)
    assert (seen.pixels == Code.PERSON).all()
    assert (lost.pixels == Code.PERSON_LOST).all() and (other.pixels == Code.PERSON_SWITCHED).all()
