"""A swapped-in device is drawn with its own leg radii and link lengths (``sim.device._apply_leg_mesh``).

Tolerances, and why:
* In-place mesh against a model compiled for the device: both are the same float64 vertices
  rounded to float32 (``mesh_vert``): a few 1e-8 m at 0.33 m; asserted 1e-7 m.
* Radius seen in the image: each edge line of leg i, back-projected with the true camera, is a
  plane through the camera centre tangent to the link, at distance R_i from its axis. At
  640 x 480 (fx = 312.5 px, the links 0.3-0.5 m away) 1 px is 1-1.6 mm; the extraction
  locates an edge to ~0.01 px (README, vision section) and the 512-facet prism is centred on
  R to 1e-3 px, so the distance is R_i to ~15 um; asserted 1e-4 m, while the radii differ from the
  nominal 10 mm by 1 mm (the model's nominal mesh would be off by 1e-3 m).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mepam_env.device import TrueDevice
from mepam_env.kinematics import home_pose
from mepam_env.sim import MEPaMSim
from mepam_env.sim.device import apply_device
from mepam_env.vision.extraction import ExtractionSettings, extract_leg_lines

SIZE = (640, 480)
RADII_M = (0.011, 0.009, 0.0105)
LENGTHS_M = (0.335, 0.325, 0.33)


@pytest.fixture(scope="module")
def device():
    nom = TrueDevice.nominal_device()
    legs = [replace(leg, leg_radius_m=r, link_length_m=length)
            for leg, r, length in zip(nom.geometry.legs, RADII_M, LENGTHS_M)]
    return replace(nom, geometry=nom.geometry.with_legs(legs))


def _mesh(model, i, suffix=""):
    mid = model.mesh(f"leg{i}_cylinder{suffix}").id
    a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
    g = model.geom(f"leg{i}_cylinder{suffix}")
    return model.mesh_vert[a:a + n].astype(np.float64), g.pos.copy(), g.size.copy(), \
        model.geom_aabb[g.id].copy(), float(model.geom_rbound[g.id])


def _assert_same_meshes(m1, m2):
    """Every level of detail of every link (the link, its coarse and its observation copy) as compiled."""
    for i in (1, 2, 3):
        for suffix in ("", "_coarse", "_obs"):
            for a, b in zip(_mesh(m1, i, suffix), _mesh(m2, i, suffix)):
                assert np.abs(np.asarray(a) - np.asarray(b)).max() < 1e-7, (i, suffix)


def _apparent_radii_m(sim, device, pose) -> np.ndarray:
    """Distance of leg i's axis (at the middle of its link) from the planes of its two edge lines."""
    img = sim.render_camera(*SIZE)
    cam = device.camera.scaled(*SIZE)
    ext = extract_leg_lines(img, cam, device.nominal, settings=ExtractionSettings(known_direction=False))
    assert ext.ok, ext.reason
    g = device.geometry
    origins, _, y, _ = g.leg_frames()
    b = pose.vertices(g)
    lengths = np.einsum("ij,ij->i", b - origins, y)
    mid = b - lengths[:, None] * y + 0.5 * np.array(LENGTHS_M)[:, None] * y
    out = np.empty(3)
    for i in range(3):
        p = cam.to_camera(mid[i])
        n = ext.lines[i] @ cam.K  # plane normals K^T l, one per edge
        out[i] = np.mean(np.abs(n @ p) / np.linalg.norm(n, axis=1))
    return out


def test_in_place_meshes_equal_a_model_compiled_for_the_device(device):
    ref = MEPaMSim(device=device)
    sim = MEPaMSim()
    apply_device(sim, device)
    _assert_same_meshes(ref.model, sim.model)
    apply_device(sim, None)
    _assert_same_meshes(MEPaMSim().model, sim.model)
    ref.close()
    sim.close()


def test_rendered_leg_radius_is_the_true_one_after_an_in_place_swap(device):
    sim = MEPaMSim()
    pose = home_pose()
    sim.set_pose(pose)
    nominal = _apparent_radii_m(sim, device, pose)  # creates the renderer with the nominal meshes
    assert np.abs(nominal - 0.01).max() < 1e-4
    apply_device(sim, device)
    sim.reset()
    sim.set_pose(pose)
    seen = _apparent_radii_m(sim, device, pose)
    assert np.abs(seen - np.array(RADII_M)).max() < 1e-4
    ref = MEPaMSim(device=device)  # the same frame from a model compiled for the device
    ref.set_pose(pose)
    diff = np.abs(ref.render_camera(*SIZE).astype(int) - sim.render_camera(*SIZE).astype(int))
    assert (diff > 0).mean() < 1e-3
    ref.close()
    sim.close()


def test_env_reset_draws_the_device_meshes(device):
    from mepam_env.env import MEPaMHapticEnv
    env = MEPaMHapticEnv(pose_source="encoder", device_errors=device, info_mode="scalars")
    env.reset(seed=0)
    ref = MEPaMSim(device=device)
    _assert_same_meshes(ref.model, env.sim.model)
    env.close()
    ref.close()
