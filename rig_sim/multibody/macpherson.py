"""The true Macpherson linkage as a MuJoCo model, from the hard points of :mod:`.hardpoints` (what ADAMS/Car
models in the paper's Section 2, for one corner on a post).

Tree (all joints at static equilibrium = qpos 0):

* ``sprung``: the corner's sprung mass on a vertical slide ``zs`` (the rig's corner: no pitch or roll);
* ``arm``: lower control arm, hinge ``theta`` about ``arm_axis`` through o (+ raises q);
* ``rod``: the piston rod, on the top mount w (two hinges, x and y: spherical with the rotation about the strut
  held -- no tie-rod hard points are known and the rig steers nothing);
* ``knuckle``: knuckle, hub, wheel and strut tube as one body, sliding on the rod along the strut axis
  (joint ``strut``, + extension) with the coil-over on that slide: rate ks and damping cs along the axis,
  preloaded to carry the static load;
* loop closure: the ball joint q, the knuckle's q held at the arm's q by an equality ``connect``, soft as every
  MuJoCo constraint; ``SOLREF``/``SOLIMP`` below keep the gap <= 1e-6 m (measured and reported as
  ``closure_error``). The heavy bodies are in the tree and the arm carries no spring, so little force leaks
  through the constraint's softness;
* tyre: a vertical spring kt from the contact patch to the post pad (force along the world z only, like the
  paper's tyre), its integrator state the post displacement (as in :mod:`.paper_corner`); ``tyre="unilateral"``
  clamps the load at 0 (the wheel may lift off), ``"linear"`` lets it pull. No pad friction. Optional tyre
  damping ct (linear tyre only) on the wheel's velocity relative to the post: -ct zc' in the tyre actuator's
  bias, +ct zr' from a second actuator whose control is the post velocity (constant over a sample interval, the
  derivative of the linear input); MuJoCo clamps each actuator's force alone, so a unilateral tyre cannot have
  the damper inside its clamp.

Gravity acts; the strut and tyre preloads that make qpos = 0 the static equilibrium come from virtual work over
the closed linkage (:func:`static_preloads`). ``Options`` switches one modelling difference from the 2-DOF at a
time, for the attribution in docs/validation.md.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.model.params import CornerParams, KinematicsParams
from rig_sim.multibody.hardpoints import MultibodyParams
from rig_sim.multibody.mjcf import sub, to_xml
from rig_sim.multibody.twin import Twin, add_sensors, compile_xml

#: the loop's ball-joint constraint: time constant 2 ms (MuJoCo's floor: 2 time steps at 1 kHz), critically
#: damped, impedance 0.9999 -- what keeps the measured gap below 1e-6 m on the roads of docs/validation.md
SOLREF = (0.002, 1.0)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: a "massless" link or a point mass (Options.masses = "point"): 1 g, 1e-6 kg m^2 (5e-7 of mu C^2): MuJoCo needs a
#: mass and inertia > 0 on every moving body
EPS_MASS, EPS_INERTIA = 1e-3, 1e-6
TYRE_MAX = 1e9  # N: the unilateral tyre's upper force bound (none in effect)


@dataclass(frozen=True)
class Options:
    """Modelling switches (defaults: the true linkage). ``tyre``: "unilateral" | "linear"; ``gravity``: with
    gravity and preloads (False: no gravity, springs unloaded at static, as the 2-DOF's equations); ``masses``:
    "links" (arm, knuckle assembly, rod with their inertias) | "point" (links massless, mu as a point at q: the
    2-DOF's assumption); ``tyre_at``: "contact" (patch under the wheel centre) | "q" (the ball joint, the 2-DOF);
    ``caster``: False puts w at x = 0 (planar linkage); ``strut``: "axis" (coil-over along the axis fixed in the
    knuckle) | "arm_point" (spring-damper w-p with p on the arm: the modified model's strut); ``tyre_damping``
    [N s/m] on the wheel's vertical velocity relative to the post (the paper's tyre has none; linear tyre only)."""

    tyre: str = "unilateral"
    gravity: bool = True
    masses: str = "links"
    tyre_at: str = "contact"
    caster: bool = True
    strut: str = "axis"
    tyre_damping: float = 0.0

    def validate(self) -> Options:
        """Raise ``ParameterError`` naming the first bad switch."""
        for name, allowed in (("tyre", ("unilateral", "linear")), ("masses", ("links", "point")),
                              ("tyre_at", ("contact", "q")), ("strut", ("axis", "arm_point"))):
            if getattr(self, name) not in allowed:
                raise ParameterError(f"options.{name}", getattr(self, name), one_of(list(allowed)))
        if not (self.tyre_damping >= 0.0 and np.isfinite(self.tyre_damping)):
            raise ParameterError("options.tyre_damping", self.tyre_damping, "finite and >= 0 N s/m")
        if self.tyre_damping > 0.0 and self.tyre == "unilateral":
            raise ParameterError("options.tyre_damping", self.tyre_damping, "0 with a unilateral tyre (MuJoCo "
                                 "clamps each actuator alone: the damper would pull off the pad); or tyre='linear'")
        if not self.gravity and self.tyre == "unilateral":
            raise ParameterError("options.tyre", self.tyre, "'linear' when gravity is off (without gravity the "
                                 "tyre has no static load to lose)")
        return self


def _bodies(mb: MultibodyParams, p: CornerParams, opts: Options) -> dict:
    """(mass [kg], cg (3,) [m], inertia (3,) [kg m^2]) of sprung, arm, knuckle, rod for the options."""
    arm, kn, rod = mb.bodies["arm"], mb.bodies["knuckle"], mb.bodies["rod"]
    ms, mu = float(p.ms), float(p.mu)
    if opts.masses == "point":
        eps = (EPS_MASS, np.full(3, EPS_INERTIA))
        # mu at q, half on each side of the ball joint: the same kinetic energy as mu on the arm at q, and both
        # sides of the loop's constraint keep an inertia (one massless side makes it ill-conditioned)
        q = mb.point("q")
        return {"sprung": (ms - EPS_MASS, np.zeros(3), np.ones(3)), "arm": (0.5 * mu, q, eps[1]),
                "knuckle": (0.5 * mu, q, eps[1]), "rod": (eps[0], rod.cg, eps[1])}
    if not mu > arm.mass or not ms > rod.mass:
        raise ParameterError("multibody.bodies", (arm.mass, rod.mass), f"arm mass < mu = {mu} kg and rod mass < "
                             f"ms = {ms} kg (the knuckle takes mu - arm, the body ms - rod)")
    return {"sprung": (ms - rod.mass, np.zeros(3), np.ones(3)), "arm": (arm.mass, arm.cg, arm.inertia),
            "knuckle": (mu - arm.mass, kn.cg, kn.inertia), "rod": (rod.mass, rod.cg, rod.inertia)}


def _points(mb: MultibodyParams, opts: Options) -> dict:
    pts = {k: mb.point(k) for k in mb.points}
    if not opts.caster:
        pts["w"] = pts["w"] * np.array([0.0, 1.0, 1.0])
    return pts


def macpherson_xml(mb: MultibodyParams, p: CornerParams, opts: Options, dt: float,
                   preload: tuple[float, float] = (0.0, 0.0)) -> str:
    """MJCF text of the linkage; ``preload`` = (static tyre load [N], static strut force [N], + pushing)."""
    pts, bod = _points(mb, opts), _bodies(mb, p, opts)
    ks, cs, kt = float(p.ks), float(p.cs), float(p.kt)
    f_tyre, f_strut = preload
    axis = pts["w"] - pts["s"]
    root = ET.Element("mujoco", model="macpherson")
    opt = sub(root, "option", timestep=dt, integrator="RK4", solver="Newton", tolerance=1e-12, iterations=100,
              gravity=(0.0, 0.0, -9.81 if opts.gravity else 0.0))
    # no contacts (the tyre is an actuator); no constraint islands: the model is one kinematic tree, one island
    # anyway, and finding it each step costs ~5 % of the step (the same solution bit for bit)
    sub(opt, "flag", contact="disable", island="disable")
    world = sub(root, "worldbody")
    pad_at = pts["contact"] if opts.tyre_at == "contact" else pts["q"]
    sub(world, "site", name="pad", pos=pad_at)
    frames = {"sprung": [("body", np.zeros(3)), ("w_body", pts["w"])],
              "arm": [("arm", pts["o"]), ("q", pts["q"]), ("p", pts["s"])],
              "rod": [],
              "knuckle": [("contact", pts["contact"]), ("wheel_centre", pts["wheel_centre"]), ("q_k", pts["q"])]}
    joints = {"sprung": [dict(name="zs", type="slide", axis=(0, 0, 1))],
              "arm": [dict(name="theta", type="hinge", pos=pts["o"], axis=pts["arm_axis"])],
              "rod": [dict(name="top_x", type="hinge", pos=pts["w"], axis=(1, 0, 0)),
                      dict(name="top_y", type="hinge", pos=pts["w"], axis=(0, 1, 0))],
              "knuckle": [dict(name="strut", type="slide", pos=pts["s"], axis=-axis)]}
    if opts.strut == "axis":
        joints["knuckle"][0].update(stiffness=ks, springref=f_strut / ks, damping=cs)
    els = {"world": world}
    for name, parent in (("sprung", "world"), ("arm", "sprung"), ("rod", "sprung"), ("knuckle", "rod")):
        el = els[name] = sub(els[parent], "body", name=name)
        for j in joints[name]:
            sub(el, "joint", **j)
        mass, cg, inertia = bod[name]
        sub(el, "inertial", pos=cg, mass=mass, diaginertia=inertia)
        for site, pos in frames[name]:
            sub(el, "site", name=site, pos=pos)
    eq = sub(root, "equality")
    sub(eq, "connect", name="ball_joint", site1="q", site2="q_k", solref=SOLREF, solimp=SOLIMP)
    if opts.strut == "arm_point":
        l0 = float(np.linalg.norm(pts["w"] - pts["s"]))
        tendon = sub(sub(root, "tendon"), "spatial", name="strut_arm", stiffness=ks, damping=cs,
                     springlength=l0 + f_strut / ks)
        sub(tendon, "site", site="w_body")
        sub(tendon, "site", site="p")
    act = sub(root, "actuator")
    lim = dict(forcelimited="true", forcerange=(0.0, TYRE_MAX)) if opts.tyre == "unilateral" else {}
    tyre_site = "contact" if opts.tyre_at == "contact" else "q_k"
    ct = float(opts.tyre_damping)
    sub(act, "general", name="tyre", site=tyre_site, refsite="pad", gear=(0, 0, 1, 0, 0, 0), dyntype="integrator",
        gaintype="fixed", gainprm=(kt,), biastype="affine", biasprm=(f_tyre, -kt, -ct), **lim)
    if ct > 0.0:
        sub(act, "general", name="tyre_post_damping", site=tyre_site, refsite="pad", gear=(0, 0, 1, 0, 0, 0),
            gaintype="fixed", gainprm=(ct,))
    add_sensors(sub(root, "sensor"), closure=True)
    return to_xml(root)


def _set_preloads(model, mb: MultibodyParams, p: CornerParams, opts: Options, preload: tuple[float, float]) -> None:
    """Write ``preload`` (tyre load, strut force [N]) into the compiled ``model`` where compiling
    ``macpherson_xml(..., preload)`` puts it: the tyre's bias offset and the strut spring's reference length (a
    second compilation, the same model array for array)."""
    f_tyre, f_strut = preload
    ks = float(p.ks)
    model.actuator_biasprm[model.actuator("tyre").id, 0] = f_tyre
    if opts.strut == "axis":
        model.qpos_spring[model.joint("strut").qposadr[0]] = f_strut / ks
    else:
        pts = _points(mb, opts)
        model.tendon_lengthspring[model.tendon("strut_arm").id, :] = (float(np.linalg.norm(pts["w"] - pts["s"]))
                                                                       + f_strut / ks)


def macpherson(mb: MultibodyParams, p: CornerParams, kin: KinematicsParams | None = None,
               opts: Options = Options(), dt: float = 0.001, rederive: bool = False, check: bool = True) -> Twin:
    """The compiled linkage (``Twin``) with static preloads; ``rederive``: q, s, w from ``p`` and ``kin``
    (:meth:`MultibodyParams.for_corner`, a Monte Carlo design), else the file's points as they are; ``check``:
    prove the loop closes over the strut travel first (~0.1 s; a batch of designs inside Table 3 may skip it --
    a loop that fails in a run is still reported, as a blow-up)."""
    from rig_sim.multibody.sweep import check_closes, static_preloads

    opts.validate()
    p.validate()
    if rederive:
        if kin is None:
            raise ParameterError("kin", None, "KinematicsParams (top_mount_x) to re-derive the hard points")
        mb = mb.for_corner(p, kin)
    model = compile_xml(macpherson_xml(mb, p, opts, dt), "multibody.hard_points")
    tw0 = Twin(name="macpherson", model=model, xml="", zq0=float(mb.point("q")[2]), strut_joint="strut",
               closure=True, info={"options": opts})
    if check:
        check_closes(tw0, mb)
    preload = static_preloads(tw0) if opts.gravity else (0.0, 0.0)  # kinematics only: the preloads play no part
    _set_preloads(model, mb, p, opts, preload)
    changed = [f"{f.name}={getattr(opts, f.name)}" for f in dataclasses.fields(opts)
               if getattr(opts, f.name) != getattr(Options(), f.name)]
    return Twin(name="Macpherson (MuJoCo)" + (f" [{', '.join(changed)}]" if changed else ""),
                model=model, xml=macpherson_xml(mb, p, opts, dt, preload), zq0=float(mb.point("q")[2]),
                tyre_static=preload[0], strut_joint="strut",
                strut_limits=(mb.strut_compression, mb.strut_extension), closure=True,
                info={"options": opts, "preload": preload, "params": mb})
