"""A user's own 7-joint arm in a pose task (issue 31), written here and nowhere else: a KUKA-iiwa-like
chain (joint axes z y z y z y z, the LBR iiwa 14's link offsets rounded, point-ish masses 4 / 4 / 3 /
2.7 / 1.7 / 1.8 / 0.3 kg), one joint more than the pose task's six coordinates (redundant, D30), gears
100 on small SI-consistent motors (``base = "puma3"``), pressing a table. No gain is set: what runs is
what ``controller.design = "auto"`` makes of the model."""

from __future__ import annotations

import math

import numpy as np

_LINKS = [  # (origin z of the joint in its parent [m], axis, mass [kg], centre of mass z [m], inertia diagonal [kg m^2])
    (0.1575, "0 0 1", 4.0, 0.10, (0.10, 0.09, 0.02)),
    (0.2025, "0 1 0", 4.0, 0.10, (0.05, 0.018, 0.044)),
    (0.2045, "0 0 1", 3.0, 0.10, (0.08, 0.075, 0.01)),
    (0.2155, "0 1 0", 2.7, 0.07, (0.03, 0.01, 0.029)),
    (0.1845, "0 0 1", 1.7, 0.10, (0.02, 0.018, 0.005)),
    (0.2155, "0 1 0", 1.8, 0.0, (0.005, 0.0036, 0.0047)),
    (0.0810, "0 0 1", 0.3, 0.02, (0.001, 0.001, 0.001)),
]


def _urdf() -> str:
    links, joints, parent = ['<link name="base"/>'], [], "base"
    for i, (z, axis, mass, cz, (ixx, iyy, izz)) in enumerate(_LINKS, start=1):
        child = f"link{i}"
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 {z}"/>'
            f'<axis xyz="{axis}"/><limit lower="-2.9" upper="2.9" effort="100" velocity="2"/></joint>'
        )
        links.append(
            f'<link name="{child}"><inertial><origin xyz="0 0.01 {cz}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>'
        )
        parent = child
    joints.append(f'<joint name="flange" type="fixed"><parent link="{parent}"/><child link="tool0"/><origin xyz="0 0 0.045"/></joint>')
    links.append('<link name="tool0"/>')
    return '<robot name="user_arm7">' + "".join(links) + "".join(joints) + "</robot>"


URDF = _urdf()
Q0 = [0.0, 0.6, 0.0, -1.3, 0.0, 1.2, 0.0]  # rad: elbow bent, the tool about 0.55 m out, pointing down-ish
N = len(Q0)


def keys(path) -> dict:
    """Scenario overrides for the arm (on ``base = "puma3"``), with the URDF written to ``path``: a pose task
    (position and the orientation held at the initial one) along a circle of 8 cm tilted 20 deg about y,
    centred at the tool's start point, over a table whose top the lowest arc goes 14 mm into."""
    import anic

    path.write_text(URDF)
    chain = anic.load_robot(str(path), "tool0")
    X0 = np.asarray(chain.fk(np.asarray(Q0)))
    r, a = 0.08, math.radians(20.0)
    return {
        "robot.urdf": str(path),
        "robot.end_effector": "tool0",
        "robot.task_axes": ["x", "y", "z", "rx", "ry", "rz"],
        "robot.gravity": [0.0, 0.0, -9.81],
        "plant.nominal.L": [2e-3] * N,
        "plant.nominal.R": [1.0] * N,
        "plant.nominal.K_T": [0.1] * N,
        "plant.nominal.K_B": [0.1] * N,
        "plant.nominal.gear": [100.0] * N,
        "plant.nominal.rotor_inertia": [2e-5] * N,
        "plant.actual.L": [2.2e-3] * N,
        "plant.actual.R": [1.1] * N,
        "plant.actual.K_T": [0.095] * N,
        "plant.actual.K_B": [0.095] * N,
        "plant.actual.gear": [100.0] * N,
        "plant.actual.rotor_inertia": [2e-5] * N,
        "plant.friction.viscous": [0.1] * N,
        "plant.friction.coulomb": [0.3] * N,
        "plant.disturbance.tau_cos": [-0.5, 0.0, 0.2, 0.0, 0.05, 0.0, 0.0],
        "plant.disturbance.tau_sin": [0.0, 0.5, 0.0, 0.2, 0.0, 0.05, 0.0],
        "plant.disturbance.tau_freq": [2.0, 1.0, 3.0, 2.0, 1.0, 3.0, 2.0],
        "plant.disturbance.u_cos": [-0.1, 0.0, 0.05, 0.0, 0.05, 0.0, 0.0],
        "plant.disturbance.u_sin": [0.0, 0.1, 0.0, 0.05, 0.0, 0.05, 0.0],
        "plant.disturbance.u_freq": [3.0, 2.0, 1.0, 3.0, 2.0, 1.0, 3.0],
        "plant.actual.mass_scale": [1.1] * N,
        "controller.design": "auto",
        "initial.q": Q0,
        "initial.dq": [0.0] * N,
        "initial.current": [0.0] * N,
        "environment.normal": [0.0, 0.0, -1.0],
        "environment.x_e": float(-X0[2] + r * math.sin(a) - 0.014),
        "reference.plane_circle.center": X0[:3].tolist(),
        "reference.plane_circle.radius": r,
        "reference.plane_circle.normal": [-math.sin(a), 0.0, math.cos(a)],
    }
