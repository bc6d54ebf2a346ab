<!-- The rectangular prism the hand grasps: 8 x 3 x 3 cm, 100 g, lying flat.
     Its body frame: x along the 8 cm length, y across the 3 cm width the fingers close on, z up.
     Friction (1, 0.005, 1e-4) as in ../shared/FIELD-NOTES.md, where a scripted grasp passed 50 of 50. -->
<mujoco model="prism">
  <asset>
    <material name="prism" rgba="0.85 0.35 0.2 1"/>
  </asset>
  <worldbody>
    <body name="prism">
      <geom name="prism" type="box" size="0.04 0.015 0.015" mass="0.1" material="prism"
            friction="1 0.005 0.0001" condim="4"/>
      <site name="centre" type="sphere" size="0.003" rgba="1 1 1 0.6" group="3"/>
      <site name="bottom" type="sphere" pos="0 0 -0.015" size="0.003" rgba="1 1 1 0.6" group="3"/>
    </body>
  </worldbody>
</mujoco>
