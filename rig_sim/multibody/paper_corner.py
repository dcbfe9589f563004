"""The paper's modified-geometry corner as a MuJoCo model (Shojaeefard et al. 2017, Section 3, Fig. 6, Eqs 4-22).

Exactly the assumptions of ``rig_sim.model.corner`` -- built as bodies, joints and force elements, so that the
multibody set-up can be proven against ``run_test`` before the true linkage (:mod:`.macpherson`) is compared:

* sprung mass ms on a vertical slide (joint ``zs``); the arm pivot o and the strut top w move with it;
* the arm on a hinge about x at o (joint ``theta``, + raises q), mass mu as a point at q (its own inertia
  1e-12 kg m^2, MuJoCo needs one > 0: 5e-13 of mu C^2);
* the strut a spatial tendon w-p, rate ks and damping cs along it, rest length l0 (Eq. 7): its force is
  -ks (l - l0) - cs l_dot along w-p, i.e. the paper's Q2 terms;
* the tyre a vertical spring kt from q to the post: an actuator on site q, force measured along the world z
  of the pad site (so vertical only, whatever q's lateral motion), force = kt (act - zq), act = the post
  displacement zr, carried as the actuator's integrator state with ctrl = the post velocity of the sample
  interval. RK4 integrates act too, so its stages see zr at t, t + h/2, t + h -- exactly the linear input of
  ``rig_sim.engine.integrator``;
* no gravity and every spring unloaded at x = 0: the paper's equations are written about static equilibrium.

No constraint and no contact: the model is a tree with force elements only, integrated by MuJoCo's RK4 at the
rig's sample period.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from rig_sim.model.params import CornerParams
from rig_sim.multibody.mjcf import sub, to_xml
from rig_sim.multibody.twin import Twin, add_sensors, compile_xml

POINT_INERTIA = 1e-12  # kg m^2: MuJoCo needs a body inertia > 0; mu at q is a point in the paper


def paper_corner_xml(p: CornerParams, dt: float) -> tuple[str, float]:
    """(MJCF text, static height of q [m]) of the paper's corner with parameters ``p`` (SI), time step dt [s]."""
    p.validate()
    ms, mu, ks, cs, kt = (float(p.ms), float(p.mu), float(p.ks), float(p.cs), float(p.kt))
    A, B, C, alpha, th0 = (float(p.A), float(p.B), float(p.C), float(p.alpha), float(p.theta0))
    q0 = (0.0, C * math.cos(th0), -C * math.sin(th0))
    p0 = (0.0, B * math.cos(th0), -B * math.sin(th0))
    w = (0.0, A * math.cos(alpha), A * math.sin(alpha))
    l0 = math.dist(w, p0)
    root = ET.Element("mujoco", model="paper_corner")
    opt = sub(root, "option", timestep=dt, integrator="RK4", gravity=(0.0, 0.0, 0.0))
    sub(opt, "flag", contact="disable")
    world = sub(root, "worldbody")
    sub(world, "site", name="pad", pos=q0)
    body = sub(world, "body", name="sprung")
    sub(body, "joint", name="zs", type="slide", axis=(0.0, 0.0, 1.0))
    sub(body, "inertial", pos=(0.0, 0.0, 0.0), mass=ms, diaginertia=(1.0, 1.0, 1.0))
    sub(body, "site", name="body", pos=(0.0, 0.0, 0.0))
    sub(body, "site", name="w", pos=w)
    arm = sub(body, "body", name="arm")
    sub(arm, "joint", name="theta", type="hinge", pos=(0.0, 0.0, 0.0), axis=(1.0, 0.0, 0.0))
    sub(arm, "inertial", pos=q0, mass=mu, diaginertia=(POINT_INERTIA,) * 3)
    sub(arm, "site", name="arm", pos=(0.0, 0.0, 0.0))
    sub(arm, "site", name="p", pos=p0)
    sub(arm, "site", name="q", pos=q0)
    tendon = sub(root, "tendon")
    strut = sub(tendon, "spatial", name="strut", stiffness=ks, damping=cs, springlength=l0)
    sub(strut, "site", site="w")
    sub(strut, "site", site="p")
    act = sub(root, "actuator")
    sub(act, "general", name="tyre", site="q", refsite="pad", gear=(0, 0, 1, 0, 0, 0), dyntype="integrator",
        gaintype="fixed", gainprm=(kt,), biastype="affine", biasprm=(0.0, -kt, 0.0))
    add_sensors(sub(root, "sensor"), closure=False)
    return to_xml(root), q0[2]


def paper_corner(p: CornerParams, dt: float = 0.001) -> Twin:
    """The compiled paper corner (``Twin``) for parameters ``p`` and time step dt [s] (the rig's sample period)."""
    xml, zq0 = paper_corner_xml(p, dt)
    return Twin(name="paper corner (MuJoCo)", model=compile_xml(xml, "paper_corner"), xml=xml, zq0=zq0)
