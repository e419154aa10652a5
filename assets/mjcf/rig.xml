<!--
  Virtual rig of the substructure shake table test (Stehman & Nakata), paper case:
  shake table, experimental floors 1..i = 2 of a 6-floor shear building, and the
  controlled-mass system (CMS) on floor 2.  SI units (m, kg, s, N).  Every number is
  traced in README.md beside this file.  sstt_mj.experimental.mujoco_rig.build_model edits
  a copy of this model with MjSpec to the rig of a run (number of floors, masses,
  stiffness, damping, stroke, stops, timestep); this file is the paper case of
  sstt_mj/paper_case.py.

  Coordinates: every joint is a slide along world x.  table_x is the table displacement
  (absolute); story1, story2 are the story drifts x_j of docs/method.md (floor j relative to
  floor j-1); piston is the stroke (the mass relative to the top floor).
-->
<mujoco model="sstt_rig">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>

  <!-- Euler with eulerdamp disabled = plain semi-implicit (symplectic) Euler, explicit in
       the story dashpots.  implicitfast would integrate with (M + h D)^-1 while data.qacc
       and every accelerometer report M^-1: 0.7 % apart here (README "Integrator").
       Gravity is kept: on slides along x its generalized force is exactly zero. -->
  <option timestep="0.00025" integrator="Euler">
    <flag contact="disable" eulerdamp="disable" autoreset="disable"/>
  </option>

  <default>
    <default class="rig">
      <joint type="slide" axis="1 0 0"/>
      <geom contype="0" conaffinity="0"/>
      <site size="0.015" rgba="1 0.6 0 1" group="4"/>
      <default class="story">
        <!-- k = ShearBuilding().story_stiffness, c = a1 k (5 % story damping in mode 1) -->
        <joint stiffness="148596.76493834943" damping="945.9963866961099"/>
      </default>
      <default class="slab">
        <geom type="box" size="0.3 0.2 0.02" mass="35" rgba="0.55 0.6 0.68 1"/>
      </default>
      <default class="column">
        <geom type="capsule" size="0.012" mass="0" rgba="0.35 0.38 0.42 1"/>
      </default>
      <default class="visual">
        <geom mass="0" rgba="0.8 0.3 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="table" childclass="rig" pos="0 0 0.1">
      <joint name="table_x"/>
      <geom name="platen" type="box" size="0.6 0.4 0.05" mass="500" rgba="0.25 0.27 0.3 1"/>
      <site name="table_imu" pos="0 0 0.05"/>

      <body name="floor1" pos="0 0 0.55">
        <joint name="story1" class="story"/>
        <geom name="floor1_slab" class="slab"/>
        <geom name="floor1_col_a" class="column" fromto=" 0.27  0.17 -0.5  0.27  0.17 0"/>
        <geom name="floor1_col_b" class="column" fromto="-0.27  0.17 -0.5 -0.27  0.17 0"/>
        <geom name="floor1_col_c" class="column" fromto=" 0.27 -0.17 -0.5  0.27 -0.17 0"/>
        <geom name="floor1_col_d" class="column" fromto="-0.27 -0.17 -0.5 -0.27 -0.17 0"/>
        <site name="floor1_imu" pos="0 0 0.02"/>

        <body name="floor2" pos="0 0 0.5">
          <joint name="story2" class="story"/>
          <geom name="floor2_slab" class="slab"/>
          <geom name="floor2_col_a" class="column" fromto=" 0.27  0.17 -0.5  0.27  0.17 0"/>
          <geom name="floor2_col_b" class="column" fromto="-0.27  0.17 -0.5 -0.27  0.17 0"/>
          <geom name="floor2_col_c" class="column" fromto=" 0.27 -0.17 -0.5  0.27 -0.17 0"/>
          <geom name="floor2_col_d" class="column" fromto="-0.27 -0.17 -0.5 -0.27 -0.17 0"/>
          <site name="floor2_imu" pos="0 0 0.02"/>

          <!-- actuator cylinder, bolted to the top floor: its mass is part of the floor's
               35 kg, so its geoms are massless -->
          <body name="cylinder" pos="-0.08 0 0.08">
            <geom name="cylinder_barrel" class="visual" type="cylinder" size="0.045"
                  fromto="-0.15 0 0 0.1 0 0"/>
          </body>

          <!-- the controlled mass on the piston; stops at +-stroke as a joint limit whose
               soft-constraint reference is the stop's spring-damper (README "End stops") -->
          <body name="cms_mass" pos="0.17 0 0.08">
            <joint name="piston" range="-0.078 0.078"
                   solreflimit="-2377338.031986988 -616.7447487558513"
                   solimplimit="0.001 0.001 0.001 0.5 2"/>
            <geom name="cms_block" type="box" size="0.06 0.09 0.06" mass="52.7"
                  rgba="0.85 0.7 0.2 1"/>
            <geom name="piston_rod" class="visual" type="capsule" size="0.015"
                  fromto="-0.2 0 0 -0.06 0 0" rgba="0.75 0.75 0.78 1"/>
            <site name="cms_imu"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- F on the piston joint: +F on the mass, -F on the floor (the interface force
         f_m = -F, docs/method.md) -->
    <motor name="actuator_force" joint="piston" gear="1" forcerange="-24500 24500"/>
    <!-- table force; the rig's table drive (sstt_mj/experimental/table.py) computes it
         every sample (ideal table or servo) -->
    <motor name="table_drive" joint="table_x" gear="1"/>
  </actuator>

  <sensor>
    <framelinacc name="accel_table" objtype="site" objname="table_imu"/>
    <framelinacc name="accel_floor1" objtype="site" objname="floor1_imu"/>
    <framelinacc name="accel_floor2" objtype="site" objname="floor2_imu"/>
    <actuatorfrc name="load_cell" actuator="actuator_force"/>
    <jointpos name="piston_lvdt" joint="piston"/>
    <jointpos name="table_lvdt" joint="table_x"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 0"/>
  </keyframe>
</mujoco>
