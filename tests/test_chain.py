"""The n-joint chain of ``anic.robots.chain`` against Pinocchio, and against the paper's arm.

Test URDFs are written here with offsets, rotated joint frames (rpy), unaligned joint axes, full
inertia tensors, a fixed joint with its own body in the middle of the chain and a tool frame; the
JAX model built by ``load_robot`` must give Pinocchio's M (CRBA), C (``computeCoriolisMatrix``, the
Christoffel form), G, the frame position and its linear Jacobian at random states to 1e-8, and J̇
as the finite difference of J. The paper's two-link arm written as a URDF (point masses at the
tips, gravity along -y, task axes x, y) must give ``Planar2``'s M, C, G, fk, J."""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed (pip install -e '.[test]')")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import anic  # noqa: E402
from anic.robots.base import check_robot  # noqa: E402
from anic.robots.chain import load_robot  # noqa: E402

TOL = 1e-8


def _inertial(rng, mass):
    A = rng.normal(size=(3, 3))
    I = A @ A.T * 0.05 + 0.01 * np.eye(3)  # symmetric positive definite, off-diagonal terms
    c = rng.normal(0, 0.1, 3)
    return (f'<inertial><origin xyz="{c[0]} {c[1]} {c[2]}" rpy="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{I[0, 0]}" ixy="{I[0, 1]}" ixz="{I[0, 2]}" iyy="{I[1, 1]}" iyz="{I[1, 2]}" izz="{I[2, 2]}"/></inertial>')


def _urdf(rng, n, fixed_at=1):
    """A random serial chain of n revolute joints; a fixed joint with a body after joint ``fixed_at``;
    a tool link on a fixed joint at the end."""
    links = ['<link name="base"/>']
    joints = []
    parent = "base"
    for i in range(n):
        child = f"link{i + 1}"
        xyz = rng.normal(0, 0.3, 3)
        rpy = rng.uniform(-np.pi, np.pi, 3)
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        kind = "continuous" if i == n - 1 else "revolute"
        limit = '<limit lower="-10" upper="10" effort="100" velocity="10"/>' if kind == "revolute" else ""
        joints.append(f'<joint name="j{i + 1}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
                      f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
                      f'<axis xyz="{ax[0]} {ax[1]} {ax[2]}"/>{limit}</joint>')
        links.append(f'<link name="{child}">{_inertial(rng, rng.uniform(0.5, 3.0))}</link>')
        parent = child
        if i == fixed_at:
            joints.append(f'<joint name="bolt" type="fixed"><parent link="{parent}"/><child link="flange{i}"/>'
                          f'<origin xyz="0.1 -0.05 0.2" rpy="0.3 0.2 -0.1"/></joint>')
            links.append(f'<link name="flange{i}">{_inertial(rng, 0.7)}</link>')
    joints.append(f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
                  f'<origin xyz="0.05 0.02 0.15" rpy="0.1 -0.4 0.2"/></joint>')
    links.append('<link name="tool"/>')
    return '<robot name="test">' + "".join(links) + "".join(joints) + "</robot>"


@pytest.fixture(scope="module", params=[3, 6])
def robot(request, tmp_path_factory):
    rng = np.random.default_rng(request.param)
    path = tmp_path_factory.mktemp("urdf") / f"chain{request.param}.urdf"
    path.write_text(_urdf(rng, request.param))
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear = np.array([0.3, -1.2, -9.7])
    return load_robot(path, "tool", gravity=(0.3, -1.2, -9.7)), model


def _pin_q(model, theta):
    """Pinocchio's configuration for joint angles θ: (cos θ, sin θ) for a continuous joint."""
    out = []
    for j, th in zip(range(1, model.njoints), theta):
        out += [np.cos(th), np.sin(th)] if model.joints[j].nq == 2 else [th]
    return np.asarray(out)


def _states(n, k=10, seed=0):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-np.pi, np.pi, n), rng.normal(0, 2, n)) for _ in range(k)]


def test_dynamics_match_pinocchio(robot):
    chain, model = robot
    data = model.createData()
    fid = model.getFrameId("tool")
    M_, C_, G_ = jax.jit(chain.mass), jax.jit(chain.coriolis), jax.jit(chain.gravity)
    fk_, J_ = jax.jit(lambda q: chain._ee(q)[2]), jax.jit(chain.jacobian)
    for q, dq in _states(chain.n):
        qp = _pin_q(model, q)
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(np.asarray(M_(q)), M, atol=TOL)
        np.testing.assert_allclose(np.asarray(G_(q)), pin.computeGeneralizedGravity(model, data, qp), atol=TOL)
        np.testing.assert_allclose(np.asarray(C_(q, dq)), pin.computeCoriolisMatrix(model, data, qp, dq), atol=TOL)
        b = pin.rnea(model, data, qp, dq, np.zeros(chain.n))  # C q̇ + G
        np.testing.assert_allclose(np.asarray(C_(q, dq) @ dq + G_(q)), b, atol=TOL)
        pin.framesForwardKinematics(model, data, qp)
        np.testing.assert_allclose(np.asarray(fk_(q)), data.oMf[fid].translation, atol=TOL)
        pin.computeJointJacobians(model, data, qp)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(np.asarray(J_(q)), J, atol=TOL)


def test_jacobian_dot_is_the_derivative_of_the_jacobian(robot):
    chain, _ = robot
    h = 1e-6
    for q, dq in _states(chain.n, 5, seed=1):
        fd = (np.asarray(chain.jacobian(q + h * dq)) - np.asarray(chain.jacobian(q - h * dq))) / (2 * h)
        np.testing.assert_allclose(np.asarray(chain.jacobian_dot(q, dq)), fd, atol=1e-7)


def test_christoffel_form_makes_mdot_minus_2c_skew(robot):
    chain, _ = robot
    for q, dq in _states(chain.n, 5, seed=2):
        Mdot = jax.jvp(chain.mass, (jnp.asarray(q),), (jnp.asarray(dq),))[1]
        S = np.asarray(Mdot - 2 * chain.coriolis(q, dq))
        np.testing.assert_allclose(S, -S.T, atol=1e-10)


def test_gravity_is_the_gradient_of_the_potential(robot):
    chain, _ = robot
    for q, _ in _states(chain.n, 5, seed=3):
        np.testing.assert_allclose(np.asarray(jax.grad(chain.potential)(jnp.asarray(q))), np.asarray(chain.gravity(q)), atol=1e-10)


PAPER_ARM = """<robot name="paper_arm">
  <link name="base"/>
  <joint name="q1" type="continuous"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/></joint>
  <link name="link1"><inertial><origin xyz="{l1} 0 0"/><mass value="{m1}"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="q2" type="continuous"><parent link="link1"/><child link="link2"/><origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link2"><inertial><origin xyz="{l2} 0 0"/><mass value="{m2}"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="{l2} 0 0"/></joint>
  <link name="tip"/>
</robot>"""


def test_the_papers_arm_as_a_urdf_is_planar2(tmp_path):
    """Point masses at the link tips, joints about z, gravity along -y, task axes (x, y): the
    generic chain gives the closed form of Sec. 5 (M, C, G, fk, J, J̇) to 1e-12."""
    arm = anic.build(anic.resolve("case1")).plant.robot
    vals = {k: float(getattr(arm, k)) for k in ("m1", "m2", "l1", "l2")}
    path = tmp_path / "paper_arm.urdf"
    path.write_text(PAPER_ARM.format(**vals))
    chain = load_robot(path, "tip", gravity=(0.0, -float(arm.g), 0.0), task_axes=["x", "y"])
    assert chain.n == 2 and chain.names == ("q1", "q2")
    for q, dq in _states(2, 10, seed=4):
        for f in ("mass", "gravity", "fk", "jacobian"):
            np.testing.assert_allclose(np.asarray(getattr(chain, f)(q)), np.asarray(getattr(arm, f)(q)), atol=1e-12, err_msg=f)
        for f in ("coriolis", "jacobian_dot"):
            np.testing.assert_allclose(np.asarray(getattr(chain, f)(q, dq)), np.asarray(getattr(arm, f)(q, dq)), atol=1e-12, err_msg=f)
    check_robot(chain)


def test_load_robot_errors_name_the_problem(tmp_path):
    path = tmp_path / "a.urdf"
    path.write_text(PAPER_ARM.format(m1=1, m2=1, l1=1, l2=1))
    with pytest.raises(ValueError, match="'hand' is not a link or frame"):
        load_robot(path, "hand")
    with pytest.raises(ValueError, match="does not exist"):
        load_robot(tmp_path / "missing.urdf", "tip")
    with pytest.raises(ValueError, match="task_axes"):
        load_robot(path, "tip", task_axes=["x", "w"])
    with pytest.raises(ValueError, match="not moved by any joint"):
        load_robot(path, "base")
    prism = path.read_text().replace('name="q2" type="continuous"', 'name="q2" type="prismatic"').replace(
        '<axis xyz="0 0 1"/></joint>\n  <link name="link2">', '<axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>\n  <link name="link2">')
    path.write_text(prism)
    with pytest.raises(ValueError, match="only revolute and continuous"):
        load_robot(path, "tip")


@pytest.mark.slow
def test_case1_through_the_generic_chain_gives_case1(tmp_path):
    """Point 8 of issue 11: the paper's arm written as two URDFs (the nominal and the actual masses)
    and run through ``with_robot`` gives Case 1's metrics (10 s, one contact) within 1e-6 relative:
    the generic path and the closed form of Sec. 5 are the same dynamics."""
    cfg = anic.resolve("case1", {"simulation.duration": 10.0})
    arms = {}
    for which in ("nominal", "actual"):
        vals = {k: cfg[f"plant.{which}.{k}"] for k in ("m1", "m2", "l1", "l2")}
        path = tmp_path / f"{which}.urdf"
        path.write_text(PAPER_ARM.format(**vals))
        arms[which] = load_robot(path, "tip", gravity=(0.0, -cfg[f"plant.{which}.g"], 0.0), task_axes=["x", "y"])
    ref = anic.run(config=cfg).metrics
    m = anic.with_robot(anic.build(cfg), actual=arms["actual"], nominal=arms["nominal"])
    gen = anic.run(config=cfg, model=m).metrics
    assert not gen["diverged"] and gen["contact_entries"] == ref["contact_entries"] == 1
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N", "rms_vel_obs_err_rad_s", "max_abs_voltage_V"):
        assert gen[k] == pytest.approx(ref[k], rel=1e-6), k
