<!--
  mpbft-mj reusable rocket: the vehicle alone, free of scenery (assets/scene.xml includes it).

  Body frame: origin at the centre of mass, z along the vehicle's long axis (nose up), x downrange.
  Joints: a vertical slide ("altitude", metres of CoM height) and a pitch hinge ("pitch") about
  -y, so that positive pitch is nose-up in the aerospace sense (rotation about the vehicle's right).

  The numbers below are placeholders of the right shape: mpbft_mj.model.build() sets the mass,
  inertia, actuator gains and every geometry size from the validated parameter objects, so no
  physical value here is authoritative. Pitch damping and the thrust restoring moment are not in
  this file at all: the package computes them as passive forces (mjcb_passive).
-->
<mujoco model="mpbft_rocket">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="rocket">
      <joint limited="false" damping="0" stiffness="0" armature="0"/>
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.15" contype="1" conaffinity="1" group="3" rgba="0.2 0.2 0.2 1"
              friction="0.8 0.01 0.001"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hull" rgba="0.92 0.92 0.94 1" specular="0.4"/>
    <material name="band" rgba="0.10 0.10 0.12 1"/>
    <material name="nozzle" rgba="0.35 0.33 0.32 1" specular="0.6"/>
    <material name="leg" rgba="0.15 0.15 0.17 1"/>
  </asset>

  <worldbody>
    <body name="rocket" pos="0 0 0" childclass="rocket">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <joint name="altitude" type="slide" axis="0 0 1"/>
      <joint name="pitch" type="hinge" axis="0 -1 0"/>
      <site name="cg" pos="0 0 0" size="0.1"/>
      <site name="gimbal" pos="0 0 -1" size="0.1"/>
      <site name="nose" pos="0 0 1" size="0.1"/>
      <geom name="body" class="visual" type="cylinder" size="1 1" material="hull"/>
      <geom name="nose" class="visual" type="ellipsoid" size="1 1 1" material="hull"/>
      <geom name="band" class="visual" type="cylinder" size="1 0.1" material="band"/>
      <!-- The gimbaled nozzle, drawn at zero gimbal angle below the gimbal point. It is a geom of
           the rocket body, not a body of its own: in the paper's model the gimbal acts as a torque
           (the tvc actuator below) and the nozzle has no mass, so a hinged nozzle body would only
           cost MuJoCo a second body per vehicle. The sinks turn it about the gimbal point by the
           delivered angle the trace records (nozzle_rad). -->
      <geom name="nozzle" class="visual" type="cylinder" size="0.5 0.5" pos="0 0 -1.5" material="nozzle"/>
      <!-- legs and feet are added by model.build() from Geometry.leg_count -->
    </body>
  </worldbody>

  <actuator>
    <!-- thrust along the vertical slide, ctrl in newtons -->
    <motor name="thrust" joint="altitude" gear="1"/>
    <!-- thrust-vector gimbal: ctrl is the deflection in rad, gear is k_delta (N m/rad) -->
    <motor name="tvc" joint="pitch" gear="1"/>
  </actuator>

  <sensor>
    <jointpos name="pitch_pos" joint="pitch"/>
    <jointvel name="pitch_rate" joint="pitch"/>
    <jointpos name="altitude_pos" joint="altitude"/>
    <jointvel name="altitude_rate" joint="altitude"/>
    <framequat name="attitude" objtype="body" objname="rocket"/>
  </sensor>
</mujoco>
