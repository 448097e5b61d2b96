"""Forward kinematics and Jacobian: requirements section 1, presets, closed form vs DH chain."""

from __future__ import annotations

import numpy as np
import pytest

from ur10_kinematics import (
    forward_kinematics,
    forward_kinematics_and_jacobian,
    generic_forward_kinematics_and_jacobian,
    geometric_jacobian,
    get_model,
    link_transforms,
    REPORT_MODEL,
    UR_FROM_REPORT_OFFSET,
    UR_MODEL,
)

# requirements section 1 (report eq 21-28), printed to 4 decimals.
REPORT_LINKS_AT_ZERO = np.array([
    [[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0.1273], [0, 0, 0, 1]],
    [[0, 0, -1, -0.1639], [0, -1, 0, 0], [-1, 0, 0, 0.1273], [0, 0, 0, 1]],
    [[0, 0, -1, -0.1639], [0, -1, 0, 0], [-1, 0, 0, 0.7393], [0, 0, 0, 1]],
    [[0, 0, -1, -0.1639], [1, 0, 0, 0], [0, -1, 0, 1.3116], [0, 0, 0, 1]],
    [[0, -1, 0, -0.1639], [1, 0, 0, 0], [0, 0, 1, 1.4273], [0, 0, 0, 1]],
    [[0, 0, -1, -0.1639], [1, 0, 0, 0], [0, -1, 0, 1.4273], [0, 0, 0, 1]],
], dtype=float)
REPORT_R06_AT_ZERO = np.array([[0, 0, -1], [1, 0, 0], [0, -1, 0]], dtype=float)
REPORT_TOOL_AT_ZERO = np.array([-0.2561, 0.0, 1.4273])
PRESETS = ('report', 'ur')


def random_q(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Joint angles across the full joint range (rad)."""
    shape = (6,) if n is None else (n, 6)
    return rng.uniform(-2 * np.pi, 2 * np.pi, size=shape)


def vee(S: np.ndarray) -> np.ndarray:
    """(..., 3, 3) skew part -> (..., 3) vector."""
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                           S[..., 1, 0] - S[..., 0, 1]], axis=-1)


# --- requirements section 1 ----------------------------------------------------------------------

@pytest.mark.parametrize('i', range(6))
def test_link_transforms_at_zero_match_spec(i: int) -> None:
    T_links = link_transforms(np.zeros(6))
    assert T_links.shape == (6, 4, 4)
    np.testing.assert_allclose(T_links[i], REPORT_LINKS_AT_ZERO[i], atol=5e-5)


def test_tool_pose_at_zero_matches_spec() -> None:
    T_base_tool = forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(T_base_tool[:3, 3], REPORT_TOOL_AT_ZERO, atol=5e-5)
    np.testing.assert_allclose(T_base_tool[:3, :3], REPORT_R06_AT_ZERO, atol=1e-12)
    np.testing.assert_allclose(link_transforms(np.zeros(6))[5][:3, :3], REPORT_R06_AT_ZERO,
                               atol=1e-12)
    # Exact values from the table: the tool point is o6 + d6 z6 with z6 = (-1, 0, 0).
    np.testing.assert_allclose(T_base_tool[:3, 3],
                               [-0.163941 - 0.0922, 0.0, 0.1273 + 0.612 + 0.5723 + 0.1157],
                               atol=1e-12)


def test_tool_is_frame6_times_tool_offset(rng: np.random.Generator) -> None:
    Q = random_q(rng, 50)
    for model in PRESETS:
        T_links = link_transforms(Q, model)
        T_tool = forward_kinematics(Q, model)
        np.testing.assert_allclose(T_tool, T_links[:, 5] @ get_model(model).tool_matrix,
                                   atol=1e-12)


# --- presets and the two implementations ---------------------------------------------------

def test_report_and_ur_presets_describe_the_same_arm(rng: np.random.Generator) -> None:
    Q = random_q(rng, 500)
    offset = np.asarray(UR_FROM_REPORT_OFFSET)
    np.testing.assert_allclose(forward_kinematics(Q, 'report'),
                               forward_kinematics(Q + offset, 'ur'), atol=1e-12)
    np.testing.assert_allclose(geometric_jacobian(Q, 'report'),
                               geometric_jacobian(Q + offset, 'ur'), atol=1e-12)
    for q in Q[:20]:
        np.testing.assert_allclose(forward_kinematics(q, REPORT_MODEL),
                                   forward_kinematics(q + offset, UR_MODEL), atol=1e-12)


def test_ur_preset_zero_pose_is_horizontal() -> None:
    # UR's zero pose: arm along -x of the base, tool at x = a2 + a3, y = -(d4 + d6), z = d1 - d5.
    T_base_tool = forward_kinematics(np.zeros(6), 'ur')
    np.testing.assert_allclose(T_base_tool[:3, 3],
                               [-0.612 - 0.5723, -0.163941 - 0.0922, 0.1273 - 0.1157],
                               atol=1e-12)


@pytest.mark.parametrize('model', PRESETS)
@pytest.mark.parametrize('batch', [True, False], ids=['batch', 'single'])
def test_closed_form_equals_generic_chain(model: str, batch: bool,
                                          rng: np.random.Generator) -> None:
    # One call on (1000, 6), or 100 calls on (6,) each.
    Q = random_q(rng, 1000 if batch else 100)
    for q in [Q] if batch else Q:
        T_cf, J_cf = forward_kinematics_and_jacobian(q, model)
        T_dh, J_dh = generic_forward_kinematics_and_jacobian(q, model)
        assert T_cf.shape == T_dh.shape == q.shape[:-1] + (4, 4)
        assert J_cf.shape == J_dh.shape == q.shape[:-1] + (6, 6)
        np.testing.assert_allclose(T_cf, T_dh, atol=1e-12)
        np.testing.assert_allclose(J_cf, J_dh, atol=1e-12)


@pytest.mark.parametrize('model', PRESETS)
def test_single_config_entry_points_agree(model: str, rng: np.random.Generator) -> None:
    # The float fast path (ndarray (6,)) and the array path (list input) must agree.
    for q in random_q(rng, 20):
        T_fast, J_fast = forward_kinematics_and_jacobian(q, model)
        T_list, J_list = forward_kinematics_and_jacobian(q.tolist(), model)
        np.testing.assert_allclose(T_fast, T_list, atol=1e-15)
        np.testing.assert_allclose(J_fast, J_list, atol=1e-15)
        np.testing.assert_array_equal(forward_kinematics(q, model), T_fast)
        np.testing.assert_array_equal(geometric_jacobian(q, model), J_fast)


def test_results_are_homogeneous_and_orthonormal(rng: np.random.Generator) -> None:
    T = forward_kinematics(random_q(rng, 1000))
    np.testing.assert_array_equal(T[:, 3], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (1000, 4)))
    R = T[:, :3, :3]
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


# --- vectorized API ------------------------------------------------------------------------

@pytest.mark.parametrize('model', PRESETS)
def test_batch_equals_loop_of_singles(model: str, rng: np.random.Generator) -> None:
    Q = random_q(rng, 64)
    T_batch = forward_kinematics(Q, model)
    J_batch = geometric_jacobian(Q, model)
    L_batch = link_transforms(Q, model)
    T2, J2 = forward_kinematics_and_jacobian(Q, model)
    assert T_batch.shape == (64, 4, 4)
    assert J_batch.shape == (64, 6, 6)
    assert L_batch.shape == (64, 6, 4, 4)
    np.testing.assert_array_equal(T2, T_batch)
    np.testing.assert_array_equal(J2, J_batch)
    for k, q in enumerate(Q):
        np.testing.assert_allclose(T_batch[k], forward_kinematics(q, model), atol=1e-14)
        np.testing.assert_allclose(J_batch[k], geometric_jacobian(q, model), atol=1e-14)
        np.testing.assert_allclose(L_batch[k], link_transforms(q, model), atol=1e-14)


def test_batch_of_one_keeps_its_batch_axis() -> None:
    T_base_tool, J_base = forward_kinematics_and_jacobian(np.zeros((1, 6)))
    assert T_base_tool.shape == (1, 4, 4)
    assert J_base.shape == (1, 6, 6)
    assert link_transforms(np.zeros((1, 6))).shape == (1, 6, 4, 4)
    T_dh, J_dh = generic_forward_kinematics_and_jacobian(np.zeros((1, 6)))
    assert T_dh.shape == (1, 4, 4) and J_dh.shape == (1, 6, 6)


# --- Jacobian against finite differences ---------------------------------------------------

@pytest.mark.parametrize('model', PRESETS)
def test_jacobian_equals_finite_differences(model: str, rng: np.random.Generator) -> None:
    n, h = 3000, 1e-6
    Q = random_q(rng, n)
    T0, J = forward_kinematics_and_jacobian(Q, model)
    steps = h * np.eye(6)
    # (n, 6 joints, 6) perturbed configurations, evaluated in one batch each way.
    Q_plus = (Q[:, None, :] + steps).reshape(-1, 6)
    Q_minus = (Q[:, None, :] - steps).reshape(-1, 6)
    T_plus = forward_kinematics(Q_plus, model).reshape(n, 6, 4, 4)
    T_minus = forward_kinematics(Q_minus, model).reshape(n, 6, 4, 4)
    v_num = (T_plus[..., :3, 3] - T_minus[..., :3, 3]) / (2 * h)  # (n, joint, xyz)
    dR = (T_plus[..., :3, :3] - T_minus[..., :3, :3]) / (2 * h)
    w_num = vee(dR @ T0[:, None, :3, :3].transpose(0, 1, 3, 2))  # w = vee(dR R^T)
    J_num = np.concatenate([v_num, w_num], axis=2).transpose(0, 2, 1)
    np.testing.assert_allclose(J, J_num, atol=2e-8)
    # The angular part is also the joint axes: its columns are unit vectors.
    np.testing.assert_allclose(np.linalg.norm(J[:, 3:], axis=1), 1.0, atol=1e-12)


def test_jacobian_at_zero_is_rank_deficient_upright() -> None:
    # Upright and stretched (q = 0): elbow and wrist singular at once.
    s = np.linalg.svd(geometric_jacobian(np.zeros(6)), compute_uv=False)
    assert s[2] > 0.5
    np.testing.assert_allclose(s[3:], 0.0, atol=1e-12)
