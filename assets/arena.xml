<!-- Table-top arena: the table surface is the z = 0 plane; the JACO base stands on it at (0, 0.4, 0).
     Physics options: timestep 0.005 s with an elliptic friction cone and no noslip passed 50 of 50 scripted
     grasp-and-stack episodes (../shared/FIELD-NOTES.md); at 20 Hz control that is 10 physics steps a step. -->
<mujoco model="table_top">
  <option timestep="0.005" cone="elliptic" noslip_iterations="0"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <map znear="0.01"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0"
             width="100" height="100"/>
    <texture name="table" type="2d" builtin="checker" rgb1="0.55 0.45 0.35" rgb2="0.5 0.4 0.3"
             width="300" height="300" mark="edge" markrgb="0.6 0.5 0.4"/>
    <material name="table" texture="table" texrepeat="4 4" texuniform="true" reflectance="0"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="table" type="plane" size="0.8 0.8 0.1" material="table" friction="1 0.005 0.0001"
          solimp="0.95 0.99 0.001" solref="0.004 1"/>
    <camera name="front" pos="0 -0.6 0.4" xyaxes="1 0 0 0 0.5 0.866"/>
    <camera name="side" pos="0.85 -0.05 0.45" xyaxes="0 1 0 -0.45 0 0.89"/>
    <camera name="top_down" pos="0 0 1.1" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
