"""The generated URDFs: up to date, installed, and with the forward kinematics of our model.

The URDF is read back by parsers that share no code with the generator (urdf_parser_py, the
parser ROS ships as urdfdom_py, when it is installed; and always xml.etree), and its chain is
composed with scipy's rotations, so a wrong joint origin, axis or rpy convention in the
generator cannot cancel out in the check.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ur10_kinematics import forward_kinematics, geometric_jacobian, JOINT_NAMES
from ur10_kinematics.urdf import URDF_FILE_NAMES, urdf_from_model

PKG = Path(__file__).resolve().parents[1]
WS = PKG.parents[1]
SHARE = WS / 'install' / 'ur10_kinematics' / 'share' / 'ur10_kinematics' / 'urdf'
EXE = WS / 'install' / 'ur10_kinematics' / 'lib' / 'ur10_kinematics' / 'generate_urdf'
PRESETS = sorted(URDF_FILE_NAMES)
N_RANDOM = 200
EFFORT = {'shoulder_pan_joint': 330.0, 'shoulder_lift_joint': 330.0, 'elbow_joint': 150.0,
          'wrist_1_joint': 56.0, 'wrist_2_joint': 56.0, 'wrist_3_joint': 56.0}
VELOCITY = {'shoulder_pan_joint': 2.094, 'shoulder_lift_joint': 2.094}  # others: pi
R_Z_PI = np.diag([-1.0, -1.0, 1.0])


def _transform(xyz, rpy) -> np.ndarray:
    """URDF origin: translation xyz, rotation fixed-axis roll, pitch, yaw (Rz Ry Rx)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler('xyz', rpy).as_matrix()  # lowercase: extrinsic
    T[:3, 3] = xyz
    return T


def _rot_axis(axis, angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(np.asarray(axis, dtype=float) * angle).as_matrix()
    return T


class EtreeChain:
    """A URDF's joints read with xml.etree: name -> (type, parent, child, T_origin, axis)."""

    def __init__(self, text: str) -> None:
        self.root = ET.fromstring(text)
        self.joints = {}
        for j in self.root.findall('joint'):
            origin = j.find('origin')
            xyz = [float(v) for v in origin.get('xyz', '0 0 0').split()]
            rpy = [float(v) for v in origin.get('rpy', '0 0 0').split()]
            axis_el = j.find('axis')
            axis = [1.0, 0.0, 0.0] if axis_el is None else [float(v) for v in
                                                             axis_el.get('xyz').split()]
            self.joints[j.get('name')] = (j.get('type'), j.find('parent').get('link'),
                                          j.find('child').get('link'), _transform(xyz, rpy),
                                          np.array(axis))
        self.parent_joint = {child: name for name, (_, _, child, _, _) in self.joints.items()}

    def transform(self, root: str, tip: str, q: dict[str, float]) -> np.ndarray:
        """Pose of link ``tip`` in link ``root``: both composed from the tree's root."""
        return np.linalg.inv(self._from_tree_root(root, q)) @ self._from_tree_root(tip, q)

    def _from_tree_root(self, tip: str, q: dict[str, float]) -> np.ndarray:
        T = np.eye(4)
        link = tip
        while link in self.parent_joint:
            name = self.parent_joint[link]
            jtype, parent, _, T_origin, axis = self.joints[name]
            T_joint = _rot_axis(axis, q[name]) if jtype == 'revolute' else np.eye(4)
            T = T_origin @ T_joint @ T
            link = parent
        return T


def _text(preset: str) -> str:
    return (PKG / 'urdf' / URDF_FILE_NAMES[preset]).read_text(encoding='utf-8')


def _random_q(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-np.pi, np.pi, size=(N_RANDOM, 6))


@pytest.mark.parametrize('preset', PRESETS)
def test_committed_urdf_equals_the_generator(preset: str) -> None:
    assert _text(preset) == urdf_from_model(preset), (
        f'urdf/{URDF_FILE_NAMES[preset]} is stale: run `generate_urdf --output-dir '
        f'{PKG / "urdf"}` (or python -m ur10_kinematics.urdf --output-dir ...)')


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_is_installed_in_share(preset: str) -> None:
    installed = SHARE / URDF_FILE_NAMES[preset]
    assert installed.is_file(), f'{installed} missing: colcon build (scripts/env.sh ur10_env)'
    assert installed.read_text(encoding='utf-8') == _text(preset)


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_survives_ros_args_p_as_yaml(preset: str, rng: np.random.Generator) -> None:
    # README: `-p robot_description:="$(cat FILE)"`; rcl parses a -p value as YAML, which
    # folds the lines of a plain scalar, and would fail on ': ' or cut at ' #'.
    import yaml
    text = _text(preset)
    value = yaml.safe_load(text)
    assert isinstance(value, str)
    folded, original = EtreeChain(value), EtreeChain(text)
    assert folded.joints.keys() == original.joints.keys()
    q = dict(zip(JOINT_NAMES, rng.uniform(-np.pi, np.pi, 6)))
    np.testing.assert_allclose(folded.transform('base_link', 'tool0', q),
                               original.transform('base_link', 'tool0', q), atol=1e-12)


def test_generate_urdf_executable_writes_both_files(tmp_path: Path) -> None:
    proc = subprocess.run([str(EXE), '--output-dir', str(tmp_path)], capture_output=True,
                          text=True, timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(URDF_FILE_NAMES.values())
    for preset in PRESETS:
        assert (tmp_path / URDF_FILE_NAMES[preset]).read_text(encoding='utf-8') == _text(preset)
    proc = subprocess.run([str(EXE), '--model', 'report'], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0 and proc.stdout == _text('report'), proc.stderr
    proc = subprocess.run([str(EXE), '--model', 'nope'], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 2 and 'invalid choice' in proc.stderr


def test_generator_module_does_not_import_rclpy() -> None:
    code = ('import sys, ur10_kinematics.urdf; '
            "sys.exit(1 if 'rclpy' in sys.modules else 0)")
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr or 'rclpy was imported'


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_structure_names_and_limits(preset: str) -> None:
    chain = EtreeChain(_text(preset))
    assert chain.root.tag == 'robot' and chain.root.get('name') == 'ur10'
    links = {link.get('name') for link in chain.root.findall('link')}
    assert links == {'base_link', 'base', 'shoulder_link', 'upper_arm_link', 'forearm_link',
                     'wrist_1_link', 'wrist_2_link', 'wrist_3_link', 'flange', 'tool0'}
    revolute = [n for n, j in chain.joints.items() if j[0] == 'revolute']
    assert revolute == list(JOINT_NAMES)  # document order = joint order
    assert {n for n, j in chain.joints.items() if j[0] == 'fixed'} == {
        'base_link-base_fixed_joint', 'wrist_3-flange', 'flange-tool0'}
    # A tree: every link but base_link has exactly one parent joint.
    children = [j[2] for j in chain.joints.values()]
    assert sorted(children) == sorted(links - {'base_link'})
    assert chain.joints['base_link-base_fixed_joint'][1:3] == ('base_link', 'base')
    for j in chain.root.findall('joint'):
        name = j.get('name')
        if name not in JOINT_NAMES:
            assert j.find('limit') is None
            continue
        np.testing.assert_array_equal(chain.joints[name][4], [0.0, 0.0, 1.0])
        lim = j.find('limit')
        bound = np.pi if name == 'elbow_joint' else 2 * np.pi
        assert float(lim.get('lower')) == pytest.approx(-bound, abs=1e-9)
        assert float(lim.get('upper')) == pytest.approx(bound, abs=1e-9)
        assert float(lim.get('effort')) == EFFORT[name]
        assert float(lim.get('velocity')) == pytest.approx(VELOCITY.get(name, np.pi), abs=1e-9)
    # Every visual is a cylinder with a known material.
    materials = {m.get('name') for m in chain.root.findall('material')}
    visuals = chain.root.findall('link/visual')
    assert len(visuals) >= 7
    for vis in visuals:
        assert vis.find('geometry/cylinder') is not None
        assert vis.find('material').get('name') in materials


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_forward_kinematics_equals_ours_etree(preset: str,
                                                   rng: np.random.Generator) -> None:
    chain = EtreeChain(_text(preset))
    Q = _random_q(rng)
    T_ours = forward_kinematics(Q, preset)
    for q, T_base_tool in zip(Q, T_ours):
        qd = dict(zip(JOINT_NAMES, q))
        np.testing.assert_allclose(chain.transform('base', 'tool0', qd), T_base_tool,
                                   atol=1e-9)
        T_bl_tool = chain.transform('base_link', 'tool0', qd)
        np.testing.assert_allclose(T_bl_tool[:3, :3], R_Z_PI @ T_base_tool[:3, :3], atol=1e-9)
        np.testing.assert_allclose(T_bl_tool[:3, 3], R_Z_PI @ T_base_tool[:3, 3], atol=1e-9)


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_joint_axes_are_the_jacobian_axes(preset: str, rng: np.random.Generator) -> None:
    # The angular rows of the geometric Jacobian are the joint axes z_i in base axes, and each
    # linear column is z_i x (p_tool - o_i): both fixed by where the URDF puts each joint.
    chain = EtreeChain(_text(preset))
    for q in _random_q(rng)[:50]:
        qd = dict(zip(JOINT_NAMES, q))
        J_base = geometric_jacobian(q, preset)
        p_tool = chain.transform('base', 'tool0', qd)[:3, 3]
        for i, (name, link) in enumerate(zip(JOINT_NAMES, (
                'shoulder_link', 'upper_arm_link', 'forearm_link', 'wrist_1_link',
                'wrist_2_link', 'wrist_3_link'))):
            T_base_link = chain.transform('base', link, qd)
            z_i, o_i = T_base_link[:3, 2], T_base_link[:3, 3]
            np.testing.assert_allclose(J_base[3:, i], z_i, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(J_base[:3, i], np.cross(z_i, p_tool - o_i), atol=1e-9,
                                       err_msg=name)


def test_both_urdfs_show_the_same_arm(rng: np.random.Generator) -> None:
    from ur10_kinematics import convert_joint_positions
    ur, report = EtreeChain(_text('ur')), EtreeChain(_text('report'))
    for q_report in _random_q(rng)[:50]:
        q_ur = convert_joint_positions(q_report, 'report', 'ur')
        T_ur = ur.transform('base_link', 'tool0', dict(zip(JOINT_NAMES, q_ur)))
        T_report = report.transform('base_link', 'tool0', dict(zip(JOINT_NAMES, q_report)))
        np.testing.assert_allclose(T_report, T_ur, atol=1e-9)


def test_ur_urdf_has_ur_description_joint_origins() -> None:
    # ur_description's UR10 (ur.urdf.xacro with the CB3 UR10 default_kinematics.yaml):
    # same origins, so its meshes and TF frame names line up with this URDF.
    d1, a2, a3, d4, d5, d6 = 0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922
    pi = np.pi
    expected = {
        'shoulder_pan_joint': ([0, 0, d1], [0, 0, pi]),  # base_link -> base_link_inertia -> ...
        'shoulder_lift_joint': ([0, 0, 0], [pi / 2, 0, 0]),
        'elbow_joint': ([a2, 0, 0], [0, 0, 0]),
        'wrist_1_joint': ([a3, 0, d4], [0, 0, 0]),
        'wrist_2_joint': ([0, -d5, 0], [pi / 2, 0, 0]),
        'wrist_3_joint': ([0, d6, 0], [pi / 2, pi, pi]),
        'wrist_3-flange': ([0, 0, 0], [0, -pi / 2, -pi / 2]),
        'flange-tool0': ([0, 0, 0], [pi / 2, 0, pi / 2]),
        'base_link-base_fixed_joint': ([0, 0, 0], [0, 0, pi]),
    }
    chain = EtreeChain(_text('ur'))
    for name, (xyz, rpy) in expected.items():
        np.testing.assert_allclose(chain.joints[name][3], _transform(xyz, rpy), atol=1e-9,
                                   err_msg=name)


@pytest.mark.parametrize('preset', PRESETS)
def test_urdf_parser_py_reads_it_with_the_same_kinematics(preset: str,
                                                          rng: np.random.Generator) -> None:
    urdf = pytest.importorskip(
        'urdf_parser_py.urdf',
        reason='urdf_parser_py (PyPI urdf-parser-py, ROS: urdfdom_py) is not installed')
    robot = urdf.URDF.from_xml_string(_text(preset).encode('utf-8'))
    assert robot.name == 'ur10'
    assert robot.get_root() == 'base_link'
    assert robot.parent_map['base'] == ('base_link-base_fixed_joint', 'base_link')
    assert 'base' not in robot.child_map  # a leaf frame, as in ur_description
    chain = robot.get_chain('base_link', 'tool0', links=False)
    movable = [name for name in chain if robot.joint_map[name].type == 'revolute']
    assert movable == list(JOINT_NAMES)
    for name in JOINT_NAMES:
        limit = robot.joint_map[name].limit
        assert limit.effort == EFFORT[name]
        assert limit.velocity == pytest.approx(VELOCITY.get(name, np.pi), abs=1e-9)
    T_base_link_base = _transform(robot.joint_map['base_link-base_fixed_joint'].origin.xyz,
                                  robot.joint_map['base_link-base_fixed_joint'].origin.rpy)
    Q = _random_q(rng)
    T_ours = forward_kinematics(Q, preset)
    for q, T_base_tool in zip(Q, T_ours):
        qd = dict(zip(JOINT_NAMES, q))
        T = np.eye(4)
        for name in chain:
            joint = robot.joint_map[name]
            T = T @ _transform(joint.origin.xyz, joint.origin.rpy)
            if joint.type == 'revolute':
                T = T @ _rot_axis(joint.axis, qd[name])
        np.testing.assert_allclose(np.linalg.inv(T_base_link_base) @ T, T_base_tool,
                                   atol=1e-9)


@pytest.mark.parametrize('preset', PRESETS)
def test_prefixed_urdf_names_every_link_and_joint_with_the_prefix(
        preset: str, rng: np.random.Generator) -> None:
    text = urdf_from_model(preset, tf_prefix='arm1_')
    root = ET.fromstring(text)
    links = [link.get('name') for link in root.findall('link')]
    joints = [j.get('name') for j in root.findall('joint')]
    refs = [e.get('link') for j in root.findall('joint') for e in (j.find('parent'),
                                                                  j.find('child'))]
    assert all(n.startswith('arm1_') for n in links + joints + refs), (links, joints, refs)
    plain = ET.fromstring(_text(preset))
    assert sorted(links) == sorted('arm1_' + link.get('name') for link in plain.findall('link'))
    chain = EtreeChain(text)
    for q in _random_q(rng)[:20]:
        qd = {'arm1_' + n: v for n, v in zip(JOINT_NAMES, q)}
        np.testing.assert_allclose(chain.transform('arm1_base', 'arm1_tool0', qd),
                                   forward_kinematics(q, preset), atol=1e-9)
    assert urdf_from_model(preset, tf_prefix='') == _text(preset)
