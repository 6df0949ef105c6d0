<mujoco model="leader">
  <!-- Koch v1.1 leader arm, built from primitives. Every number is sourced in README.md. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="leader">
      <joint type="hinge" damping="0.07" armature="0.0001"/>
      <site group="4" size="0.004" rgba="1 0.2 0.2 1"/>
      <default class="xl330_m077">
        <position kp="7" forcerange="-0.2 0.2"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.93 0.55 0.2 1"/>
        <default class="servo">
          <geom type="box" rgba="0.12 0.12 0.13 1"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" rgba="0.4 0.6 0.9 0.5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="leader">
      <geom name="base_plate" class="visual" type="box" size="0.04 0.035 0.004" pos="0 0 0.004"/>
      <geom name="base_column" class="visual" type="box" size="0.014 0.014 0.0165" pos="0 0 0.0245"/>
      <geom name="pan_servo" class="servo" size="0.01 0.013 0.017" pos="0 0 0.058"/>
      <geom name="base_collision" class="collision" type="box" size="0.04 0.035 0.0205"
        pos="0 0 0.0205" mass="0.15"/>
      <body name="shoulder" pos="0 0 0.075">
        <joint name="shoulder_pan" axis="0 0 1" range="-2.2 2.2"/>
        <geom name="lift_servo" class="servo" size="0.01 0.013 0.017" pos="0.018 0 0.005"/>
        <geom name="shoulder_collision" class="collision" type="box" size="0.01 0.013 0.017"
          pos="0.018 0 0.005" mass="0.03"/>
        <body name="upper_arm" pos="0.018 0 0.005">
          <joint name="shoulder_lift" axis="0 -1 0" range="-1.57 0.6"/>
          <geom name="upper_arm_link" class="visual" type="capsule" size="0.008"
            fromto="0 0 0.016 0 0 0.079"/>
          <geom name="elbow_servo" class="servo" size="0.01 0.017 0.013" pos="0 0 0.095"/>
          <geom name="upper_arm_collision" class="collision" type="capsule" size="0.008"
            fromto="0 0 0.016 0 0 0.095" mass="0.03"/>
          <body name="forearm" pos="0 0 0.095">
            <joint name="elbow_flex" axis="0 1 0" range="-1.57 1.45"/>
            <geom name="forearm_link" class="visual" type="capsule" size="0.008"
              fromto="0.016 0 0 0.084 0 0"/>
            <geom name="wrist_flex_servo" class="servo" size="0.01 0.017 0.013" pos="0.1 0 0"/>
            <geom name="forearm_collision" class="collision" type="capsule" size="0.008"
              fromto="0.016 0 0 0.1 0 0" mass="0.03"/>
            <body name="wrist" pos="0.1 0 0">
              <joint name="wrist_flex" axis="0 1 0" range="-2.0 2.0"/>
              <geom name="roll_servo" class="servo" size="0.017 0.01 0.013" pos="0.018 0 0"/>
              <geom name="wrist_collision" class="collision" type="box" size="0.017 0.01 0.013"
                pos="0.018 0 0" mass="0.022"/>
              <body name="handle" pos="0.03 0 0">
                <joint name="wrist_roll" axis="1 0 0" range="-3.14 3.14"/>
                <geom name="trigger_servo" class="servo" size="0.017 0.01 0.013"
                  pos="0.018 0 0"/>
                <geom name="grip" class="visual" type="capsule" size="0.009" fromto="0.03 0 0 0.09 0 0"/>
                <geom name="handle_collision" class="collision" type="capsule" size="0.009"
                  fromto="0.008 0 0 0.09 0 0" mass="0.03"/>
                <site name="ee" pos="0.09 0 0"/>
                <body name="trigger" pos="0.03 0 -0.012">
                  <joint name="gripper" axis="0 1 0" range="-1.6 0.03"/>
                  <geom name="trigger_lever" class="visual" type="box" size="0.02 0.004 0.003"
                    pos="0.02 0 0"/>
                  <geom name="trigger_collision" class="collision" type="box"
                    size="0.02 0.004 0.003" pos="0.02 0 0" mass="0.004"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- The base is welded to the world, so MuJoCo's parent-child filter does not apply. -->
    <exclude body1="base" body2="shoulder"/>
  </contact>

  <actuator>
    <position name="shoulder_pan" class="xl330_m077" joint="shoulder_pan" ctrlrange="-2.2 2.2"/>
    <position name="shoulder_lift" class="xl330_m077" joint="shoulder_lift" ctrlrange="-1.57 0.6"/>
    <position name="elbow_flex" class="xl330_m077" joint="elbow_flex" ctrlrange="-1.57 1.45"/>
    <position name="wrist_flex" class="xl330_m077" joint="wrist_flex" ctrlrange="-2.0 2.0"/>
    <position name="wrist_roll" class="xl330_m077" joint="wrist_roll" ctrlrange="-3.14 3.14"/>
    <position name="gripper" class="xl330_m077" joint="gripper" ctrlrange="-1.6 0.03"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.172 0.086 0.7 0 0" ctrl="0 -0.172 0.086 0.7 0 0"/>
  </keyframe>
</mujoco>
