<!--
  Quarter car with an ELEMRD (Wei et al., WEVJ 2025, 16(8) 455, Figure 15 and Table 7).

  This file is the *template*: regen_mj.model.build_quarter_car compiles it with MjSpec and writes
  every physical number (masses, Ks, Kt, the static-equilibrium geometry, the road heightfield)
  from regen_mj.params, so the numbers below are the paper's defaults only so that the file also
  loads and sits at rest on its own (tests/test_model.py keeps the two in step).

  Coordinates: z up; the car travels along +x. qpos is zero at static equilibrium:
    heave      = zs, sprung-mass displacement [m]
    suspension = zs - zt, suspension deflection (SWS), positive in extension [m]
  Tire: the actuator "tire" is a linear spring of exactly Kt [N/m] between the contact patch and
  ctrl = road height under the patch (site transmission, length = patch height in the world,
  force = Kt (ctrl - z_patch), pushing only: lift-off). No MuJoCo contact is used anywhere; the
  heightfield only shows the road.
  ELEMRD: the actuator "elemrd" applies ctrl = F [N] along the suspension with the paper's sign
  (F > 0 pushes the body down and the wheel up, so a damper has F v >= 0 for v = zs' - zt').
  The carrier is a mocap body moved along x at the vehicle speed; the car hangs from it.
-->
<mujoco model="quarter_car">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>

  <default>
    <default class="quarter_car">
      <joint type="slide" damping="0" armature="0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1" density="0"/>
      </default>
    </default>
  </default>

  <asset>
    <hfield name="road" nrow="2" ncol="2" size="50 1.0 0.05 0.1"/>
    <texture name="road_grid" type="2d" builtin="checker" rgb1="0.35 0.35 0.37" rgb2="0.30 0.30 0.32"
             width="256" height="256"/>
    <material name="road" texture="road_grid" texrepeat="40 2" reflectance="0"/>
    <material name="body" rgba="0.20 0.45 0.75 1"/>
    <material name="tire" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" rgba="0.75 0.75 0.78 1"/>
    <material name="elemrd" rgba="0.85 0.55 0.15 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -4 6" dir="0 0.5 -1" directional="true"/>
    <site name="world_reference" pos="0 0 0" size="0.01"/>
    <geom name="road" class="visual" type="hfield" hfield="road" material="road" pos="0 0 -0.05"/>

    <body name="carrier" mocap="true" pos="0 0 0">
      <camera name="side" pos="0 -3.2 0.75" xyaxes="1 0 0 0 0.2 1"/>
      <camera name="chase" pos="-4 -2.5 1.6" xyaxes="0.53 -0.85 0 0.25 0.16 0.95"/>
      <body name="body" childclass="quarter_car" pos="0 0 0.63038">
        <joint name="heave" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="360" diaginertia="60 60 60"/>
        <geom name="body_shell" class="visual" type="box" size="0.45 0.35 0.08" pos="0 0 0.08" material="body"/>
        <geom name="elemrd_cylinder" class="visual" type="cylinder" size="0.04 0.11" pos="0 -0.2 -0.11" material="elemrd"/>
        <site name="body_imu" pos="0 0 0" size="0.02"/>
        <body name="wheel" pos="0 0 -0.35">
          <joint name="suspension" axis="0 0 -1" stiffness="19000" springref="0.185874"/>
          <inertial pos="0 0 0" mass="40" diaginertia="1.2 2.0 1.2"/>
          <geom name="tire" class="visual" type="cylinder" size="0.3 0.1" euler="1.5708 0 0" material="tire"/>
          <geom name="rim" class="visual" type="cylinder" size="0.18 0.102" euler="1.5708 0 0" material="rim"/>
          <geom name="elemrd_rod" class="visual" type="capsule" size="0.015 0.12" pos="0 -0.2 0.12" material="rim"/>
          <site name="wheel_imu" pos="0 0 0" size="0.02"/>
          <site name="contact_patch" pos="0 0 -0.3" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="elemrd" joint="suspension" gear="-1" ctrlrange="-20000 20000"/>
    <general name="tire" site="contact_patch" refsite="world_reference" gear="0 0 1 0 0 0"
             gainprm="200000" biastype="affine" biasprm="0 -200000 0"
             ctrlrange="-1000 1000" forcerange="0 10000000"/>
  </actuator>

  <sensor>
    <accelerometer name="body_accel" site="body_imu"/>
    <accelerometer name="wheel_accel" site="wheel_imu"/>
    <jointpos name="suspension_deflection" joint="suspension"/>
    <jointvel name="suspension_velocity" joint="suspension"/>
    <actuatorfrc name="elemrd_force" actuator="elemrd"/>
    <actuatorfrc name="tire_force" actuator="tire"/>
    <framepos name="contact_patch_pos" objtype="site" objname="contact_patch"/>
  </sensor>

  <keyframe>
    <key name="static_equilibrium" qpos="0 0" qvel="0 0" ctrl="0 0" mpos="0 0 0" mquat="1 0 0 0"/>
  </keyframe>
</mujoco>
