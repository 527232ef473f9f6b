"""A user's own 3-joint arm, written here and nowhere else (issue 20, point 3): yaw-pitch-pitch, full
inertia tensors with off-diagonal terms, offset joints and centres of mass, links 4 / 3 / 1.5 kg, gears
120 / 110 / 100 on the PUMA's motors (``base = "puma3"``) with small rotors (2e-5 kg m², the PUMA's are
10x), pressing a board tilted 15 deg. No gain
is set: what runs is what ``controller.design = "auto"`` makes of the model."""

from __future__ import annotations

import math

import numpy as np

URDF = """<robot name="user_arm">
  <link name="base"/>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="column"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
  <link name="column"><inertial><origin xyz="0.01 0.005 0.15"/><mass value="4"/>
    <inertia ixx="0.035" ixy="0.001" ixz="0.002" iyy="0.034" iyz="-0.001" izz="0.012"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="column"/><child link="upper"/><origin xyz="0 0.06 0.30"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="upper"><inertial><origin xyz="0.18 0.01 0.0"/><mass value="3"/>
    <inertia ixx="0.004" ixy="0.0008" ixz="-0.0005" iyy="0.045" iyz="0.0002" izz="0.044"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.35 -0.05 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="60" velocity="3"/></joint>
  <link name="fore"><inertial><origin xyz="0.14 0 0.005"/><mass value="1.5"/>
    <inertia ixx="0.0015" ixy="0.0002" ixz="0.0003" iyy="0.012" iyz="0.0" izz="0.0118"/></inertial></link>
  <joint name="tool" type="fixed"><parent link="fore"/><child link="tool0"/><origin xyz="0.30 0 0"/></joint>
  <link name="tool0"/>
</robot>"""

Q0 = [0.2, -0.5, 1.4]  # rad: the tool about 0.5 m out, 0.25 m up
TILT = math.radians(15.0)


def keys(path) -> dict:
    """Scenario overrides for the arm (on ``base = "puma3"``), with the URDF written to ``path``."""
    path.write_text(URDF)
    # the board's normal, tilted 15 deg about x (into the board; place() sets where it is)
    n = [0.0, math.sin(TILT), -math.cos(TILT)]
    return {
        "robot.urdf": str(path),
        "robot.end_effector": "tool0",
        "plant.nominal.gear": [120.0, 110.0, 100.0],
        "plant.actual.gear": [120.0, 110.0, 100.0],
        "plant.nominal.rotor_inertia": [2e-5, 2e-5, 2e-5],  # kg m^2: small servo motors (the PUMA's are 10x)
        "plant.actual.rotor_inertia": [2e-5, 2e-5, 2e-5],
        "plant.friction.viscous": [2.0, 2.0, 1.0],
        "plant.friction.coulomb": [3.0, 3.0, 1.5],
        "initial.q": Q0,
        "initial.current": [0.0, 0.0, 0.0],
        "environment.normal": n,
    }


def place(cfg_keys: dict) -> dict:
    """The task placed from the tool's start point X0 (world frame): a circle of 8 cm centred at X0 in a
    plane tilted 20 deg against the board (about the world x axis), the board placed so that the
    circle's lowest arc goes 14 mm into it (the arm moves in the air above it and presses along the rest,
    as puma3 does on its table)."""
    import anic

    chain = anic.load_robot(cfg_keys["robot.urdf"], cfg_keys["robot.end_effector"])
    X0 = np.asarray(chain.fk(np.asarray(Q0)))
    n_b = np.asarray(cfg_keys["environment.normal"])
    a = TILT + math.radians(20.0)
    r = 0.08
    return {
        **cfg_keys,
        "reference.plane_circle.center": X0.tolist(),
        "reference.plane_circle.radius": r,
        "reference.plane_circle.normal": [0.0, -math.sin(a), math.cos(a)],
        "environment.x_e": float(n_b @ X0 + r * math.sin(math.radians(20.0)) - 0.014),
    }
