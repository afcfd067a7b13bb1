"""The leg camera's link meshes: which copy each render draws, and what the coarse copies cost in pixels.

* Facet error: a link drawn as an N-gon prism of vertex radius ``R_v = 2R / (1 + cos(pi/N))`` has
  its silhouette within ``R_v (1 - cos(pi/N)) / 2`` of the true radius R, i.e. an edge moves by at
  most ``f R_v (1 - cos(pi/N)) / (2 d)`` px at depth d (``facet_sagitta_px``). The rule tested here
  is computed by hand from that formula, not by the code under test.
* Observation frames (32 facets instead of 512): a pixel can change only if its centre lies within
  the two silhouettes' distance of an edge. The links are at least 0.1 m from the camera, so with
  ``s`` the 32-facet bound at 0.1 m (0.011 px at 96 x 72) and ``P`` the bands' outline length (px,
  counted in the 512-facet frame as the black/white neighbour pairs), at most about ``2 s P`` pixels
  change, plus the pixels at the links' ends (a few per end); bound here ``2 s P + 4 per end``.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mepam_env.kinematics import sample_workspace_poses  # noqa: E402
from mepam_env.sim import MEPaMSim, SimOptions  # noqa: E402
from mepam_env.sim.model import (COARSE_LEG_GEOM_GROUP, LEG_GEOM_GROUP, OBS_GEOM_GROUP,  # noqa: E402
                                 leg_mesh_group)
from mepam_env.vision.extraction import leg_detection as LD  # noqa: E402


def _sagitta_px(cam, radius_m: float, n: int, depth_m: float) -> float:
    rv = 2.0 * radius_m / (1.0 + math.cos(math.pi / n))
    return max(cam.fx_px, cam.fy_px) * rv * (1.0 - math.cos(math.pi / n)) / (2.0 * depth_m)


@pytest.fixture(scope="module")
def sims():
    fine = MEPaMSim(options=SimOptions(leg_facet_tol_px=0.0, obs_leg_facets=512))
    default = MEPaMSim()
    yield default, fine
    default.close()
    fine.close()


def test_link_copies_in_the_model(sims):
    sim, _ = sims
    m = sim.model
    o = sim.options
    for i in (1, 2, 3):
        for suffix, group, facets in (("", LEG_GEOM_GROUP, o.leg_facets),
                                      ("_coarse", COARSE_LEG_GEOM_GROUP, o.leg_facets_coarse),
                                      ("_obs", OBS_GEOM_GROUP, o.obs_leg_facets)):
            g = m.geom(f"leg{i}_cylinder{suffix}")
            assert int(g.group[0]) == group
            assert int(m.mesh_vertnum[int(g.dataid[0])]) == 2 * facets
            assert g.bodyid[0] == m.body(f"leg{i}_link").id
            assert float(g.contype[0]) == 0 and float(g.conaffinity[0]) == 0
    # the copies add no mass: same body masses and inertias as without them (explicit inertia)
    assert np.all(np.isfinite(m.body_mass)) and m.body(f"leg1_link").mass[0] == pytest.approx(sim.params.link_mass_kg)


def test_mesh_group_follows_the_facet_error_rule(sims):
    sim, fine = sims
    r = sim.params.leg_radius_m
    tol = sim.options.leg_facet_tol_px
    for w, h in ((96, 72), (320, 240), (640, 480), (1024, 768), (2048, 1536)):
        cam = sim.camera.scaled(w, h)
        coarse_ok = _sagitta_px(cam, r, sim.options.leg_facets_coarse, 0.1) <= tol
        assert leg_mesh_group(cam, sim.params, sim.options) == (COARSE_LEG_GEOM_GROUP if coarse_ok else LEG_GEOM_GROUP)
        assert leg_mesh_group(cam, fine.params, fine.options) == LEG_GEOM_GROUP  # tolerance 0: always the links
    # the defaults: coarse copies at 640 x 480, the 512-facet links at the paper's 2048 x 1536
    assert leg_mesh_group(sim.camera.scaled(640, 480), sim.params, sim.options) == COARSE_LEG_GEOM_GROUP
    assert leg_mesh_group(sim.camera, sim.params, sim.options) == LEG_GEOM_GROUP


def _drawn_geoms(sim, width, height):
    r = sim._renderer(width, height, sim.options.leg_camera_offsamples)
    scn = r.scene
    names = {mujoco.mj_id2name(sim.model, mujoco.mjtObj.mjOBJ_GEOM, scn.geoms[k].objid) for k in range(scn.ngeom)}
    return names


def test_each_render_draws_one_copy(sims):
    sim, _ = sims
    sim.reset()
    sim.render_camera(640, 480)
    assert _drawn_geoms(sim, 640, 480) == {f"leg{i}_cylinder_coarse" for i in (1, 2, 3)}
    sim.render_camera(2048, 1536)
    assert _drawn_geoms(sim, 2048, 1536) == {f"leg{i}_cylinder" for i in (1, 2, 3)}
    sim.render_observation(96, 72)
    assert _drawn_geoms(sim, 96, 72) == {f"leg{i}_cylinder_obs" for i in (1, 2, 3)}
    with MEPaMSim(options=SimOptions(leg_camera_offsamples=4, leg_camera_scene="all")) as v0:
        v0.render_observation(96, 72)  # v0: every part, the 512-facet links, no copies
        names = _drawn_geoms(v0, 96, 72)
    assert {f"leg{i}_cylinder" for i in (1, 2, 3)} <= names and not any("_coarse" in n or "_obs" in n for n in names)


@pytest.mark.parametrize("k", range(4))
def test_observation_frame_matches_the_fine_links(sims, k):
    sim, fine = sims
    pose = sample_workspace_poses(np.random.default_rng(41), 4)[k]
    sim.set_pose(pose)
    fine.set_pose(pose)
    obs = sim.render_observation(96, 72)
    ref = fine.render_observation(96, 72)  # 512-facet links
    assert obs.dtype == np.uint8 and obs.shape == (72, 96, 3)
    assert set(np.unique(ref)) <= {0, 255} and set(np.unique(obs)) <= {0, 255}
    white = ref[:, :, 0] > 127
    outline = int((white[:, 1:] != white[:, :-1]).sum() + (white[1:] != white[:-1]).sum())
    assert outline > 100  # the three bands are in the frame
    s = _sagitta_px(sim.camera.scaled(96, 72), sim.params.leg_radius_m, sim.options.obs_leg_facets, 0.1)
    changed = int(np.any(obs != ref, axis=2).sum())
    assert changed <= 2 * s * outline + 4 * 6


def test_pencil_normal_matches_the_vectorised_one():
    rng = np.random.default_rng(3)
    for _ in range(50):
        v = rng.normal(size=3)
        v[2] *= rng.choice([0.0, 1e-3, 1.0])
        p = rng.uniform(0, 640, 2)
        e = LD.pencil_normal(v, p)
        ref = LD.pencil_normals(v, p[None])[0]
        np.testing.assert_allclose(e, ref, rtol=0, atol=1e-14)
        assert math.hypot(*e) == pytest.approx(1.0, abs=1e-14)
        d = v[:2] - v[2] * p  # e is perpendicular to the pencil line's direction
        assert abs(e[0] * d[0] + e[1] * d[1]) <= 1e-12 * np.linalg.norm(d)


@pytest.mark.parametrize("bad", [dict(leg_facets_coarse=4), dict(obs_leg_facets=True), dict(obs_leg_facets=16.5),
                                 dict(leg_facet_tol_px=-0.1), dict(leg_facet_tol_px=float("nan"))])
def test_bad_facet_options_raise(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=f"SimOptions.{name}"):
        SimOptions(**bad)
