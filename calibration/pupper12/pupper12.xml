<!-- pupper12: a 12-joint hobby quadruped of the Mini Pupper class, described from published
     dimensions (body 0.20 x 0.11 x 0.05 m, upper leg 0.055 m, lower leg 0.060 m, about 0.65 kg),
     with primitive geoms. Written for gaitbot's worked example (calibration/README.md):
     gaitbot import-robot calibration/pupper12/pupper12.xml --servo sts3215 --out my-pupper
     Frame: x forward, y left, z up; every joint's qpos 0 is the legs hanging straight down. -->
<mujoco model="pupper12">
  <compiler angle="degree"/>
  <default>
    <geom contype="1" conaffinity="1" rgba="0.8 0.8 0.85 1"/>
    <joint damping="0.05"/>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="ground" type="plane" size="2 2 0.1"/>
    <body name="base_link" pos="0 0 0.14">
      <freejoint/>
      <geom name="body" type="box" size="0.10 0.055 0.025" mass="0.35"/>
      <body name="fl_hip_link" pos="0.075 0.042 0">
        <joint name="fl_hip" axis="1 0 0" range="-35 35"/>
        <geom type="box" size="0.018 0.012 0.015" mass="0.03" contype="0" conaffinity="0"/>
        <body name="fl_upper_link" pos="0 0.025 0">
          <joint name="fl_upper" axis="0 1 0" range="-90 90"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.055" size="0.008" mass="0.025"/>
          <body name="fl_lower_link" pos="0 0 -0.055">
            <joint name="fl_lower" axis="0 1 0" range="-150 10"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.006" mass="0.015"/>
            <geom name="fl_foot" type="sphere" pos="0 0 -0.06" size="0.01" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="fr_hip_link" pos="0.075 -0.042 0">
        <joint name="fr_hip" axis="1 0 0" range="-35 35"/>
        <geom type="box" size="0.018 0.012 0.015" mass="0.03" contype="0" conaffinity="0"/>
        <body name="fr_upper_link" pos="0 -0.025 0">
          <joint name="fr_upper" axis="0 1 0" range="-90 90"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.055" size="0.008" mass="0.025"/>
          <body name="fr_lower_link" pos="0 0 -0.055">
            <joint name="fr_lower" axis="0 1 0" range="-150 10"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.006" mass="0.015"/>
            <geom name="fr_foot" type="sphere" pos="0 0 -0.06" size="0.01" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="rl_hip_link" pos="-0.075 0.042 0">
        <joint name="rl_hip" axis="1 0 0" range="-35 35"/>
        <geom type="box" size="0.018 0.012 0.015" mass="0.03" contype="0" conaffinity="0"/>
        <body name="rl_upper_link" pos="0 0.025 0">
          <joint name="rl_upper" axis="0 1 0" range="-90 90"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.055" size="0.008" mass="0.025"/>
          <body name="rl_lower_link" pos="0 0 -0.055">
            <joint name="rl_lower" axis="0 1 0" range="-150 10"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.006" mass="0.015"/>
            <geom name="rl_foot" type="sphere" pos="0 0 -0.06" size="0.01" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="rr_hip_link" pos="-0.075 -0.042 0">
        <joint name="rr_hip" axis="1 0 0" range="-35 35"/>
        <geom type="box" size="0.018 0.012 0.015" mass="0.03" contype="0" conaffinity="0"/>
        <body name="rr_upper_link" pos="0 -0.025 0">
          <joint name="rr_upper" axis="0 1 0" range="-90 90"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.055" size="0.008" mass="0.025"/>
          <body name="rr_lower_link" pos="0 0 -0.055">
            <joint name="rr_lower" axis="0 1 0" range="-150 10"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.06" size="0.006" mass="0.015"/>
            <geom name="rr_foot" type="sphere" pos="0 0 -0.06" size="0.01" mass="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
