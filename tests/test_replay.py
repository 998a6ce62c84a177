"""The 3D replay (symse3.replay): an offline HTML file of MeshCat's viewer, checked in a real
headless Chromium with every request outside the file refused: the scene has the robot's
bodies, the animation moves them as ``robot.fk`` says at two times, and a frame is not blank."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from symse3 import replay, se3, sim
from symse3.ocp import solve_robot_motion
from symse3.robot import mobile_manipulator

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-gl=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]


@pytest.fixture(scope="module")
def run():
    return sim.simulate(duration=6.0)


@pytest.fixture(scope="module")
def page_file(run, tmp_path_factory):
    return run.replay(tmp_path_factory.mktemp("replay") / "paper.html")


def test_a_six_second_run_is_a_small_file(page_file):
    text = page_file.read_text()
    assert page_file.stat().st_size < 3e6                     # measured 1.4 MB
    assert "set_animation" in text and "http://" not in text.split("<script>")[-1]


def test_bad_joints_are_refused(tmp_path):
    robot = mobile_manipulator()
    with pytest.raises(ValueError, match="expected"):
        replay.replay(robot, [0.0, 1.0], np.zeros((2, 3)), tmp_path / "x.html")
    with pytest.raises(ValueError, match="increasing"):
        replay.replay(robot, [0.0, 0.0], np.zeros((2, robot.nq)), tmp_path / "x.html")
    with pytest.raises(ValueError, match="finite"):
        replay.replay(robot, [0.0, 1.0], np.full((2, robot.nq), np.nan), tmp_path / "x.html")


def test_quaternions_are_the_rotations():
    rng = np.random.default_rng(0)
    R = np.array([se3.exp(np.r_[rng.normal(0, 2, 3), 0, 0, 0])[:3, :3] for _ in range(50)]
                 + [se3.exp([np.pi, 0, 0, 0, 0, 0])[:3, :3]])
    x, y, z, w = replay._quaternions(R).T
    back = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                              1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                              1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                              1)], 1)
    np.testing.assert_allclose(back, R, rtol=0, atol=1e-14)


def test_an_optimal_motion_replays(tmp_path):
    robot = mobile_manipulator()
    goal = robot.fk(sim.PAPER_Q0) @ se3.exp([0.0, 0.0, 0.3, 0.2, 0.1, 0.0])
    motion = solve_robot_motion(robot, sim.PAPER_Q0, goal, 3.0, N=20)
    out = motion.replay(tmp_path / "ocp.html")
    assert out.stat().st_size < 2e6 and "set_animation" in out.read_text()


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (Debian: apt-get install chromium; "
                    ".ci/run installs it)")
def test_the_replay_plays_offline_in_chromium(run, page_file):
    playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is in the test "
                                     "extra")
    robot = run._robot
    outside, errors = [], []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 1000, "height": 700})

        def route(r):
            if r.request.url.startswith("file:"):
                return r.continue_()
            outside.append(r.request.url)
            return r.abort()

        page.route("**/*", route)
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(page_file.as_uri())
        page.wait_for_function("window.symse3Replay !== undefined")
        state = page.evaluate("""(times) => {
            const r = window.symse3Replay, v = r.viewer;
            v.animator.pause();
            const root = v.scene_tree.find(["meshcat"]).object;
            const out = {root: Array.from(root.matrixWorld.elements), at: []};
            for (const t of times) {
                v.animator.seek(t);
                v.scene.updateMatrixWorld(true);
                out.at.push(r.bodies.map(b => Array.from(
                    v.scene_tree.find(b.split("/").filter(s => s)).object.matrixWorld.elements)));
            }
            out.n = r.bodies.length;
            out.duration = v.animator.duration;
            return out;
        }""", [1.0, 4.0])
        shot = page.screenshot()
        browser.close()
    assert outside == [] and errors == []
    assert state["n"] == robot.nq and abs(state["duration"] - 6.0) < 1e-9
    root_inv = np.linalg.inv(np.array(state["root"]).reshape(4, 4).T)
    poses = {}
    for t, bodies in zip((1.0, 4.0), state["at"], strict=True):
        k = int(np.argmin(np.abs(run.times - t)))
        expected = replay._poses(robot, run.q[k:k + 1])[0]
        seen = np.array([root_inv @ np.array(m).reshape(4, 4).T for m in bodies])
        np.testing.assert_allclose(seen, expected[:-1], rtol=0, atol=1e-5)  # float32 keys
        tip = seen[-1] @ robot.chain.tip_placement
        np.testing.assert_allclose(tip, robot.fk(run.q[k]), rtol=0, atol=1e-5)
        poses[t] = seen
    assert np.abs(poses[1.0][-1][:3, 3] - poses[4.0][-1][:3, 3]).max() > 0.05   # it moved
    import io

    from PIL import Image
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("L"), dtype=float)
    assert pixels.std() > 10                                                     # not blank


def test_a_urdfs_own_geometry_lands_on_its_links():
    """The Panda of example-robot-data on a planar base: its URDF's collision meshes (its
    visual ones are 11 MB of COLLADA), each on the body that carries its link, where
    Pinocchio's forward kinematics puts the link's frame (its origin in the link included)."""
    pytest.importorskip("pinocchio")
    from symse3.figures import fig_panda_mobile_base

    try:
        robot = fig_panda_mobile_base.robot()
    except ValueError as err:                      # example-robot-data is optional
        pytest.skip(str(err))
    import pinocchio as pin

    from symse3 import replay

    shapes = replay._file_shapes(robot)
    assert sum(s["type"] == "BufferGeometry" for _, s, _ in shapes) >= 9  # links 0-7, hand
    assert {b for b, _, _ in shapes} == set(range(2, robot.nq))  # the base body and the arm's
    q = robot.random_configurations(1, 3)[0]
    bodies = replay._poses(robot, q[None])[0]
    model, data = robot.pin_model, robot.pin_model.createData()
    pin.framesForwardKinematics(model, data, robot.pin_configuration(q))
    links = [f"panda_link{k}" for k in range(8)] + ["panda_hand", "panda_leftfinger"]
    for name in links:                  # each link's frame on its body, as Pinocchio has it
        i = model.getFrameId(name)
        body = robot.chain.body_of[int(model.frames[i].parentJoint)]
        np.testing.assert_allclose(bodies[body] @ model.frames[i].placement.homogeneous,
                                   data.oMf[i].homogeneous, rtol=0, atol=1e-12)


def test_meshes_are_read_from_stl_and_obj(tmp_path):
    """A tetrahedron written as binary STL, ASCII STL and OBJ (a quad face as two triangles)
    reads back as the same triangle corners."""
    import struct

    from symse3.replay._urdf import read_mesh

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    corners = v[np.array(faces).ravel()]
    binary = b"\0" * 80 + struct.pack("<I", len(faces)) + b"".join(
        struct.pack("<12fH", 0, 0, 0, *v[list(f)].ravel(), 0) for f in faces)
    (tmp_path / "b.stl").write_bytes(binary)
    def facet(f):
        return ("facet normal 0 0 0\nouter loop\n"
                + "".join(f"vertex {a} {b} {c}\n" for a, b, c in v[list(f)])
                + "endloop\nendfacet\n")

    ascii_stl = "solid t\n" + "".join(facet(f) for f in faces) + "endsolid t\n"
    (tmp_path / "a.stl").write_text(ascii_stl)
    (tmp_path / "m.obj").write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v)
                                    + "".join(f"f {i + 1} {j + 1} {k + 1}\n" for i, j, k in faces))
    for name in ("b.stl", "a.stl", "m.obj"):
        np.testing.assert_array_equal(read_mesh(tmp_path / name), corners)
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert read_mesh(tmp_path / "q.obj").shape == (6, 3)


def test_a_receding_run_replays(tmp_path):
    from symse3.ocp import receding

    out = receding.replay(receding.run("casteljau", duration=0.3), tmp_path / "receding.html")
    text = out.read_text()
    assert out.stat().st_size < 2e6 and "set_animation" in text and "casteljau planner" in text
