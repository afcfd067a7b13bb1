import sys, os, json, tempfile, shutil
sys.path.insert(0, "tests/mutation")
import run_mutation as m
from pathlib import Path
checks = [
 ("mepam_env/kinematics/_kernels.py", 441, "tests/test_kinematics_truth.py::test_assembly_modes_normal_z_and_quartic_root"),
 ("mepam_env/kinematics/workspace.py", 43, "tests/test_kinematics_truth.py::test_workspace_sampler_stays_in_its_box"),
 ("mepam_env/kinematics/_kernels.py", 51, "tests/test_kinematics_truth.py::test_ik_refuses_exactly_the_poses_whose_sliding_length_leaves_the_link"),
 ("mepam_env/vision/_kernels.py", 359, m.VISION_SOURCE_TEST),
 ("mepam_env/vision/_kernels.py", 345, m.VISION_SOURCE_TEST),
 ("mepam_env/kinematics/workspace.py", 10, "tests/test_kinematics_truth.py::test_workspace_box_with_zero_ranges_pins_those_coordinates"),
 ("mepam_env/kinematics/velocity.py", 18, "tests/test_kinematics_truth.py::test_singular_jacobian_is_a_6x6_zero_matrix"),
 ("mepam_env/vision/_kernels.py", 369, m.VISION_SOURCE_TEST),
]
os.environ.update(NUMBA_DISABLE_JIT="1")
for n in m.PRELOAD:
    try: __import__(n)
    except ImportError: pass
base = Path(tempfile.mkdtemp(prefix="mutverify_"))
m.make_copy(base)
out = open("tests/mutation/results_rerun.jsonl", "w")
for f, k, test in checks:
    orig = (m.ROOT / f).read_text()
    src, desc = m.mutant_source(m.ROOT / f, k)
    (base / f).write_text(src)
    st, dt = m.run_tests_forked(base, [test], 300)
    (base / f).write_text(orig)
    rec = dict(file=f, site=k, mutation=desc, status=st, seconds=round(dt, 1), test=test)
    print(rec, flush=True); out.write(json.dumps(rec) + "\n"); out.flush()
shutil.rmtree(base)
