<!--
  The two-link planar arm of models/two_link_arm.urdf (dobc_ros plant two_link_arm: Slotine & Li,
  Example 9.2) as a MuJoCo model, with what the URDF (the controller's model) does not have:
    * a payload: a 0.5 kg body at the tool point, 1 m from the elbow (a point mass plus a small inertia);
    * joint damping 0.3 N m s/rad and dry friction (frictionloss) 0.2 N m on both joints.
  Same geometry as the URDF: motion in the x-y plane, both hinges about z (parallel to gravity, so
  gravity does no work: the "horizontal" arm), q = 0 along x, link 2's centre of mass at
  lce (cos 30 deg, -sin 30 deg). Torques enter through motor actuators, one per joint, gear 1, no
  ctrlrange: the saturation is the simulator's (saturation_lower/upper).
  integrator implicitfast (MuJoCo's recommended integrator with joint damping); timestep 1 ms.
-->
<mujoco model="two_link_arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.6 0.6 0.8 1"/>
    <joint type="hinge" axis="0 0 1" damping="0.3" frictionloss="0.2"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="shoulder"/>
      <inertial pos="0.5 0 0" mass="1.0" diaginertia="0.12 0.12 0.12"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
      <body name="link2" pos="1 0 0">
        <joint name="elbow"/>
        <inertial pos="0.5196152422706632 -0.3 0" mass="2.0" diaginertia="0.25 0.25 0.25"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.03"/>
        <body name="payload" pos="1 0 0">
          <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
          <geom type="sphere" size="0.06" rgba="0.8 0.3 0.3 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1"/>
    <motor name="elbow_motor" joint="elbow" gear="1"/>
  </actuator>
</mujoco>
