"""The open multibody twin of the front corner, built in MuJoCo (docs/validation.md).

Two models, both generated as MJCF from our parameters (no hand-kept XML):

* :mod:`rig_sim.multibody.paper_corner` -- the paper's modified-geometry corner exactly as modelled (sprung mass
  on a vertical slide, arm hinged at o with mu at q, strut spring-damper w-p, vertical tyre spring at q). It
  equals ``rig_sim.engine.run_test`` to round-off: the proof that the multibody set-up (input, integrator,
  outputs) is right, so that the second model measures modelling, not set-up.
* :mod:`rig_sim.multibody.macpherson` -- the true Macpherson linkage from the 3-D hard points of the vehicle
  YAML (:mod:`rig_sim.multibody.hardpoints`): lower arm, knuckle with strut tube, piston rod sliding in it,
  coil-over along the strut axis, the loop closed at the ball joint q by an equality constraint, the tyre at the
  contact patch (optionally unilateral).

:mod:`rig_sim.multibody.simulate` runs either model (or a batch of them, ``mujoco.rollout``) on the rig's post
displacement; :mod:`rig_sim.multibody.linearise` gives its modes; :mod:`rig_sim.multibody.sweep` its kinematic
curves. Only ``rig_sim.apps`` imports this package.
"""
