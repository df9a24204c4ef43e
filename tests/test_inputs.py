"""The input files that travel with Ray tasks (``vcc_pipeline.inputs``), without Ray: a
stand-in object store, and a worker's node simulated by a temporary directory of its own.
The real cluster runs them in tests/test_ray_cluster.py."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import pytest

from vcc_pipeline import inputs
from vcc_pipeline.config import load_pipeline, load_pipeline_data
from vcc_pipeline.scenes import load

from .conftest import write

REPO = Path(__file__).resolve().parents[1]
#: a one-joint arm beside two mesh obstacles: one beside the file, one in a package of
#: its own (package.xml), found through [scene] package_paths
URDF = """<?xml version="1.0"?>
<robot name="meshy">
  <link name="world"/>
  <link name="post"><collision><geometry><mesh filename="meshes/post.obj"/></geometry></collision></link>
  <joint name="w1" type="fixed"><parent link="world"/><child link="post"/><origin xyz="0.5 0 0"/></joint>
  <link name="rock"><collision><geometry><mesh filename="package://rocks/rock.obj"/></geometry></collision>
    <visual><geometry><mesh filename="package://rocks/gone.obj"/></geometry></visual></link>
  <joint name="w2" type="fixed"><parent link="world"/><child link="rock"/><origin xyz="-0.5 0 0"/></joint>
  <link name="arm"><collision><origin xyz="0.3 0 0"/><geometry><box size="0.6 0.05 0.05"/></geometry></collision></link>
  <joint name="shoulder" type="revolute"><parent link="world"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""
CUBE = "".join(f"v {x} {y} {z}\n" for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05))
CUBE += "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"
PIPELINE = """
[scene]
file = "robot/meshy.urdf"
package_paths = ["pkgs"]
[sampler]
num_samples = 20
seeds_file = "seeds.csv"
[visibility]
backend = "fcl"
[inflator]
backend = "oracle-zo"
"""


class Store:
    """Ray's ``put``/``get``, counting the fetches."""

    def __init__(self) -> None:
        self.blobs: dict[int, bytes] = {}
        self.fetched: list[int] = []

    def put(self, data: bytes) -> int:
        self.blobs[len(self.blobs)] = data
        return len(self.blobs) - 1

    def get(self, ref: int) -> bytes:
        self.fetched.append(ref)
        return self.blobs[ref]


@pytest.fixture
def project(tmp_path) -> Path:
    d = tmp_path / "project"
    write(d / "robot" / "meshy.urdf", URDF)
    write(d / "robot" / "meshes" / "post.obj", CUBE)
    write(d / "pkgs" / "rocks" / "package.xml", "<package><name>rocks</name></package>")
    write(d / "pkgs" / "rocks" / "rock.obj", CUBE)
    write(d / "seeds.csv", "0.5\n")
    return write(d / "pipeline.toml", PIPELINE)


@pytest.fixture
def node(tmp_path, monkeypatch) -> Path:
    """A worker node's own temporary directory."""
    d = tmp_path / "node-tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    monkeypatch.setattr(inputs, "_ROOTS", {})
    return d


def test_the_files_a_run_reads(project):
    d = project.parent
    files = inputs.input_files(load_pipeline(project))
    # the scene, its collision mesh, the package's manifest and mesh, the seeds file; not
    # the missing visual mesh, nor the pipeline file (its data travel in the task)
    expected = ["robot/meshy.urdf", "robot/meshes/post.obj", "pkgs/rocks/package.xml", "pkgs/rocks/rock.obj"]
    assert files == sorted(d / p for p in [*expected, "seeds.csv"])


def test_meshes_of_installed_packages_stay_behind():
    """iiwa7's meshes come from the installed pybullet_data: each node has its own."""
    files = inputs.input_files(load_pipeline(REPO / "pipelines" / "iiwa7.toml"))
    assert files == [REPO / "scenes" / "iiwa7_shelves.urdf"]
    assert inputs.installed(Path(__import__("pybullet_data").getDataPath()))
    assert not inputs.installed(REPO / "scenes")


def test_a_worker_runs_on_the_copies_alone(project, node, tmp_path):
    """Packed on the driver, the project moved away, materialised on the node: the
    rewritten configuration loads the same scene (its meshes, its package) from the
    copies, and the paths map back to the driver's."""
    config = load_pipeline(project)
    store = Store()
    bundle = inputs.pack(store, inputs.input_files(config))
    assert len(store.blobs) == 4  # the two meshes are one content, sent once
    resolved = config.resolved()
    reference = load(config).checker
    shutil.move(project.parent, tmp_path / "elsewhere")

    root = inputs.materialise(store, bundle)
    assert root.is_relative_to(node)
    local = inputs.localize(resolved, bundle, root)
    assert local["scene"]["file"] == str(root) + resolved["scene"]["file"]
    assert local["scene"]["package_paths"] == [str(root) + resolved["scene"]["package_paths"][0]]
    assert local["sampler"]["seeds_file"] == str(root) + resolved["sampler"]["seeds_file"]
    assert local["visibility"] == resolved["visibility"]
    checker = load(load_pipeline_data(local, None)).checker
    q = [[a] for a in (-3.0, -1.5, 0.0, 1.5, 3.0)]
    assert (checker.check_points(q) == reference.check_points(q)).all()
    assert json.loads(inputs.restore(json.dumps(local), root)) == json.loads(json.dumps(resolved))


def test_each_content_reaches_a_node_once(project, node):
    """A second bundle naming the same contents fetches nothing; a file changed on the
    driver is a new content and a new folder."""
    store = Store()
    files = inputs.input_files(load_pipeline(project))
    first = inputs.pack(store, files)
    inputs.materialise(store, first)
    assert sorted(store.fetched) == [0, 1, 2, 3]
    inputs._ROOTS.clear()  # another worker process of the same node
    assert inputs.materialise(store, inputs.pack(store, files)).name == first.key
    assert sorted(store.fetched) == [0, 1, 2, 3]
    files[-1].write_text("-0.5\n")
    changed = inputs.pack(store, files)
    root = inputs.materialise(store, changed)
    assert changed.key != first.key and len(store.fetched) == 5
    assert (root / files[-1].relative_to("/")).read_text() == "-0.5\n"


def test_localize_reaches_into_dataclasses_and_leaves_the_rest(project, node):
    """Worker initargs such as a robot scene object (a frozen dataclass with paths)."""
    config = load_pipeline(project)
    store = Store()
    bundle = inputs.pack(store, inputs.input_files(config))
    root = inputs.materialise(store, bundle)
    scene = load(config).scene
    local = inputs.localize((scene, "/not/packed", 0.05), bundle, root)
    assert local[0].file == root / scene.file.relative_to("/")
    assert local[0].options.package_paths == (root / scene.options.package_paths[0].relative_to("/"),)
    assert local[0].packages == {"rocks": root / scene.packages["rocks"].relative_to("/")}
    assert local[1:] == ("/not/packed", 0.05)
    assert inputs.localize(scene, inputs.InputBundle(()), root) is scene


def test_a_checker_pickled_whole_unpickles_onto_the_copies(project, node, tmp_path):
    """oracle-zo sends its checker as a pickle of its own (bytes in the initargs): the
    robot scene inside points at the node's copies when unpickled in a Ray call."""
    import pickle

    config = load_pipeline(project)
    store = Store()
    bundle = inputs.pack(store, inputs.input_files(config))
    reference = load(config).checker
    blob = pickle.dumps(reference)
    shutil.move(project.parent, tmp_path / "elsewhere")
    root = inputs.materialise(store, bundle)
    with inputs.active(bundle, root):
        checker = pickle.loads(blob)
    assert checker.scene.file == root / reference.scene.file.relative_to("/")
    q = [[a] for a in (-3.0, -1.5, 0.0, 1.5, 3.0)]
    assert (checker.check_points(q) == reference.check_points(q)).all()
    with pytest.raises(Exception, match=r"meshy\.urdf: model file not found"):
        pickle.loads(blob)  # outside a Ray call: the driver's path, gone
