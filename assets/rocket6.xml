<!--
  mpbft-mj reusable rocket, six degrees of freedom: the vehicle alone, free of scenery.

  Body frame (as the planar model's): origin at the body's centre of mass, z along the long axis
  (nose up), x downrange. Attitude axes in the aerospace sense for a vehicle whose nose is its
  forward axis: pitch is rotation about -y, yaw about +x, roll about +z.

  Two gimbal models, picked by mpbft_mj.model6.build6 (the other's elements are deleted):
  * "thrust-force" (the physical nozzle): the nozzle is a body of its own with mass and inertia,
    hung from the gimbal point by two hinges in series (a Cardan gimbal: pitch, then yaw in the
    pitched frame). Position servos drive the hinges to the delivered gimbal angles. The thrust is
    a force along the nozzle's axis at the gimbal point (the "thrust" site's z), so the control
    moment, the side force and the nozzle's reaction on the body (tail-wags-dog) all come from
    MuJoCo's geometry. The gimbal's travel is the servos' (their targets are clamped to it).
  * "ideal-torque" (the paper's model): no nozzle body; the thrust acts along the body axis at the
    gimbal point and the gimbal is a pure torque about the pitch and yaw axes (k_delta per rad).

  A roll-torque actuator (reaction-control thrusters lumped into one torque, with its limit) acts
  in both. Every number here is a placeholder: build6() sets masses, inertias, positions, servo
  gains and limits from the validated parameters.

  Transmissions: the torques act on the free joint's rotational degrees of freedom (body axes), so
  MuJoCo's cost per vehicle stays the same however many vehicles share a model. The thrust motors
  are site transmissions (the force follows the nozzle or the body), whose moment arms MuJoCo fills
  as long as the whole model's degrees of freedom; the engine, which flies many vehicles in one
  model, builds without them and applies the same force from the same frames in its passive forces
  (mpbft_mj.engine6); these motors are what that law is tested against.
-->
<mujoco model="mpbft_rocket6">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.80665"/>

  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <joint damping="0" stiffness="0" armature="0"/>
  </default>

  <worldbody>
    <body name="rocket" pos="0 0 0">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <site name="cg" pos="0 0 0" size="0.1"/>
      <site name="gimbal" pos="0 0 -1" size="0.1"/>
      <geom name="body" type="cylinder" size="1 1" rgba="0.92 0.92 0.94 1"/>
      <body name="nozzle" pos="0 0 -1">
        <inertial pos="0 0 -0.5" mass="1" diaginertia="1 1 1"/>
        <joint name="gimbal_pitch" type="hinge" axis="0 1 0"/>
        <joint name="gimbal_yaw" type="hinge" axis="-1 0 0"/>
        <site name="thrust" pos="0 0 0" size="0.05"/>
        <geom name="nozzle" type="cylinder" size="0.3 0.5" pos="0 0 -0.5" rgba="0.35 0.33 0.32 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- thrust-force: along the nozzle axis at the gimbal point; ctrl in newtons -->
    <motor name="thrust" site="thrust" gear="0 0 1 0 0 0"/>
    <position name="gimbal_pitch" joint="gimbal_pitch" kp="1" kv="1"/>
    <position name="gimbal_yaw" joint="gimbal_yaw" kp="1" kv="1"/>
    <!-- ideal-torque: thrust along the body axis at the gimbal point; gimbal torques in N m -->
    <motor name="thrust_body" site="gimbal" gear="0 0 1 0 0 0"/>
    <motor name="torque_pitch" joint="free" gear="0 0 0 0 -1 0"/>
    <motor name="torque_yaw" joint="free" gear="0 0 0 1 0 0"/>
    <!-- both: roll torque about the long axis, N m (its limit is the ctrl range) -->
    <motor name="roll" joint="free" gear="0 0 0 0 0 1" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
