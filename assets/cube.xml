<!-- The cube the prism is stacked on: 5 cm, 300 g. Body frame axes along its faces, z up. -->
<mujoco model="cube">
  <asset>
    <material name="cube" rgba="0.2 0.45 0.8 1"/>
  </asset>
  <worldbody>
    <body name="cube">
      <geom name="cube" type="box" size="0.025 0.025 0.025" mass="0.3" material="cube"
            friction="1 0.005 0.0001" condim="4"/>
      <site name="centre" type="sphere" size="0.003" rgba="1 1 1 0.6" group="3"/>
      <site name="top" type="sphere" pos="0 0 0.025" size="0.003" rgba="1 1 1 0.6" group="3"/>
    </body>
  </worldbody>
</mujoco>
