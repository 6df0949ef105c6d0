<mujoco model="follower">
  <!-- Koch v1.1 follower arm, built from primitives. Every number is sourced in README.md. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="follower">
      <site group="4" size="0.004" rgba="1 0.2 0.2 1"/>
      <default class="xl430">
        <joint damping="0.8" armature="0.002"/>
        <position kp="45" forcerange="-1.4 1.4"/>
      </default>
      <default class="xl330">
        <joint damping="0.25" armature="0.001"/>
        <position kp="17" forcerange="-0.5 0.5"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.95 0.95 0.92 1"/>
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
    <body name="base" childclass="follower">
      <geom name="base_plate" class="visual" type="box" size="0.045 0.035 0.004" pos="0 0 0.004"/>
      <geom name="pan_servo" class="servo" size="0.0143 0.0233 0.017" pos="0 0 0.025"/>
      <geom name="base_collision" class="collision" type="box" size="0.045 0.035 0.021" pos="0 0 0.021"
        mass="0.12"/>
      <body name="shoulder" pos="0 0 0.025">
        <joint name="shoulder_pan" class="xl430" axis="0 0 1" range="-2.2 2.2"/>
        <geom name="lift_servo" class="servo" size="0.017 0.0233 0.0143" pos="0.012 0 0.0159"/>
        <geom name="shoulder_collision" class="collision" type="box" size="0.017 0.0233 0.0143"
          pos="0.012 0 0.0159" mass="0.077"/>
        <body name="upper_arm" pos="0.012 0 0.0159">
          <joint name="shoulder_lift" class="xl430" axis="0 -1 0" range="-1.57 0.6"/>
          <geom name="upper_arm_link" class="visual" type="capsule" size="0.011"
            fromto="0 0 0.02 0 0 0.092"/>
          <geom name="elbow_servo" class="servo" size="0.01 0.013 0.017" pos="0 0 0.108"/>
          <geom name="upper_arm_collision" class="collision" type="capsule" size="0.011"
            fromto="0 0 0.02 0 0 0.108" mass="0.043"/>
          <body name="forearm" pos="0 0 0.108">
            <joint name="elbow_flex" class="xl330" axis="0 1 0" range="-1.57 1.45"/>
            <geom name="forearm_link" class="visual" type="capsule" size="0.01"
              fromto="0.016 0 0 0.084 0 0"/>
            <geom name="wrist_flex_servo" class="servo" size="0.01 0.013 0.017" pos="0.1 0 0"/>
            <geom name="forearm_collision" class="collision" type="capsule" size="0.01"
              fromto="0.016 0 0 0.1 0 0" mass="0.038"/>
            <body name="wrist" pos="0.1 0 0">
              <joint name="wrist_flex" class="xl330" axis="0 1 0" range="-2.0 2.0"/>
              <geom name="wrist_link" class="visual" type="box" size="0.012 0.01 0.008"
                pos="0.022 0 0"/>
              <geom name="wrist_collision" class="collision" type="box" size="0.012 0.01 0.008"
                pos="0.022 0 0" mass="0.028"/>
              <body name="hand" pos="0.045 0 0">
                <joint name="wrist_roll" class="xl330" axis="1 0 0" range="-3.14 3.14"/>
                <geom name="gripper_servo" class="servo" size="0.017 0.013 0.01"
                  pos="0.012 0 0.012"/>
                <geom name="fixed_finger" class="visual" type="box" size="0.03 0.003 0.008"
                  pos="0.037 0.008 0"/>
                <geom name="hand_collision" class="collision" type="box" size="0.03 0.012 0.012"
                  pos="0.03 0 0.004" mass="0.03"/>
                <site name="ee" pos="0.067 0 0"/>
                <body name="jaw" pos="0.012 -0.006 0">
                  <joint name="gripper" class="xl330" axis="0 0 1" range="-1.6 0.03"/>
                  <geom name="moving_finger" class="visual" type="box" size="0.027 0.003 0.008"
                    pos="0.027 -0.002 0"/>
                  <geom name="jaw_collision" class="collision" type="box" size="0.027 0.003 0.008"
                    pos="0.027 -0.002 0" mass="0.008"/>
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
    <position name="shoulder_pan" class="xl430" joint="shoulder_pan" ctrlrange="-2.2 2.2"/>
    <position name="shoulder_lift" class="xl430" joint="shoulder_lift" ctrlrange="-1.57 0.6"/>
    <position name="elbow_flex" class="xl330" joint="elbow_flex" ctrlrange="-1.57 1.45"/>
    <position name="wrist_flex" class="xl330" joint="wrist_flex" ctrlrange="-2.0 2.0"/>
    <position name="wrist_roll" class="xl330" joint="wrist_roll" ctrlrange="-3.14 3.14"/>
    <position name="gripper" class="xl330" joint="gripper" ctrlrange="-1.6 0.03"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -0.15 -0.025 0.741 0 0" ctrl="0 -0.15 -0.025 0.741 0 0"/>
  </keyframe>
</mujoco>
