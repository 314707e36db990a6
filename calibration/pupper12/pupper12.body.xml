<mujoco model="pupper12">
  <compiler angle="radian" meshdir="pupper12.meshes"/>

  <default>
    <joint damping="0.05"/>
    <geom rgba="0.8 0.8 0.85 1"/>
  </default>

  <worldbody>
    <body name="base_link">
      <geom name="body" size="0.1 0.055 0.025" type="box" contype="2" conaffinity="2" mass="0.35"/>
      <body name="fl_hip_link" pos="0.075 0.042 0">
        <joint name="fl_hip" range="-0.610865 0.610865" axis="1 0 0"/>
        <geom size="0.018 0.012 0.015" type="box" contype="0" conaffinity="0" mass="0.03"/>
        <body name="fl_upper_link" pos="0 0.025 0">
          <joint name="fl_upper" range="-1.5708 1.5708" axis="0 1 0"/>
          <geom name="fl_upper_link-geom0" size="0.008 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" conaffinity="2" mass="0.025"/>
          <body name="fl_lower_link" pos="0 0 -0.055">
            <joint name="fl_lower" range="-2.61799 0.174533" axis="0 1 0"/>
            <geom name="fl_lower_link-geom0" size="0.006 0.03" pos="0 0 -0.03" type="capsule" contype="2" conaffinity="2" mass="0.015"/>
            <geom name="fl_foot" size="0.01" pos="0 0 -0.06" contype="2" conaffinity="2" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="fr_hip_link" pos="0.075 -0.042 0">
        <joint name="fr_hip" range="-0.610865 0.610865" axis="1 0 0"/>
        <geom size="0.018 0.012 0.015" type="box" contype="0" conaffinity="0" mass="0.03"/>
        <body name="fr_upper_link" pos="0 -0.025 0">
          <joint name="fr_upper" range="-1.5708 1.5708" axis="0 1 0"/>
          <geom name="fr_upper_link-geom0" size="0.008 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" conaffinity="2" mass="0.025"/>
          <body name="fr_lower_link" pos="0 0 -0.055">
            <joint name="fr_lower" range="-2.61799 0.174533" axis="0 1 0"/>
            <geom name="fr_lower_link-geom0" size="0.006 0.03" pos="0 0 -0.03" type="capsule" contype="2" conaffinity="2" mass="0.015"/>
            <geom name="fr_foot" size="0.01" pos="0 0 -0.06" contype="2" conaffinity="2" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="rl_hip_link" pos="-0.075 0.042 0">
        <joint name="rl_hip" range="-0.610865 0.610865" axis="1 0 0"/>
        <geom size="0.018 0.012 0.015" type="box" contype="0" conaffinity="0" mass="0.03"/>
        <body name="rl_upper_link" pos="0 0.025 0">
          <joint name="rl_upper" range="-1.5708 1.5708" axis="0 1 0"/>
          <geom name="rl_upper_link-geom0" size="0.008 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" conaffinity="2" mass="0.025"/>
          <body name="rl_lower_link" pos="0 0 -0.055">
            <joint name="rl_lower" range="-2.61799 0.174533" axis="0 1 0"/>
            <geom name="rl_lower_link-geom0" size="0.006 0.03" pos="0 0 -0.03" type="capsule" contype="2" conaffinity="2" mass="0.015"/>
            <geom name="rl_foot" size="0.01" pos="0 0 -0.06" contype="2" conaffinity="2" mass="0.005"/>
          </body>
        </body>
      </body>
      <body name="rr_hip_link" pos="-0.075 -0.042 0">
        <joint name="rr_hip" range="-0.610865 0.610865" axis="1 0 0"/>
        <geom size="0.018 0.012 0.015" type="box" contype="0" conaffinity="0" mass="0.03"/>
        <body name="rr_upper_link" pos="0 -0.025 0">
          <joint name="rr_upper" range="-1.5708 1.5708" axis="0 1 0"/>
          <geom name="rr_upper_link-geom0" size="0.008 0.0275" pos="0 0 -0.0275" type="capsule" contype="2" conaffinity="2" mass="0.025"/>
          <body name="rr_lower_link" pos="0 0 -0.055">
            <joint name="rr_lower" range="-2.61799 0.174533" axis="0 1 0"/>
            <geom name="rr_lower_link-geom0" size="0.006 0.03" pos="0 0 -0.03" type="capsule" contype="2" conaffinity="2" mass="0.015"/>
            <geom name="rr_foot" size="0.01" pos="0 0 -0.06" contype="2" conaffinity="2" mass="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
