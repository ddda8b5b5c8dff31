<?xml version="1.0" encoding="UTF-8"?>
<recording format="clothtool-recording" schema="1" writer="clothtool 0.1.0">
 <header>
  <units length="m" time="s" up="z"/>
  <sampling rate_hz="10"/>
  <cloth name="tiny" rows="3" cols="3" width="0.5" height="0.5" particles="9" radius="0.0015"/>
  <grasp_points>
   <grasp_point id="0" name="c0" kind="corner" particles="0"/>
   <grasp_point id="1" name="c1" kind="corner" particles="2"/>
   <grasp_point id="2" name="c2" kind="corner" particles="8"/>
   <grasp_point id="3" name="c3" kind="corner" particles="6"/>
   <grasp_point id="4" name="m01" kind="edge_mid" particles="1"/>
   <grasp_point id="5" name="m12" kind="edge_mid" particles="5"/>
   <grasp_point id="6" name="m23" kind="edge_mid" particles="7"/>
   <grasp_point id="7" name="m30" kind="edge_mid" particles="3"/>
  </grasp_points>
  <task sequence="1PC" repetition="0" seed="7">
   <state label="FL"/>
   <state label="FO_1C"/>
   <tag key="note" value="a &amp; b"/>
  </task>
 </header>
 <topology triangles="8">0 1 4 0 4 3 1 2 5 1 5 4 3 4 7 3 7 6 4 5 8 4 8 7</topology>
 <frames>
  <frame index="0">
   <time ns="0" s="0.0"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
  <frame index="1">
   <time ns="100000000" s="0.1"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="0" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
  <frame index="2">
   <time ns="200000000" s="0.2"/>
   <controller side="left" x="-0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <controller side="right" x="0.35" y="-0.35" z="0.3" qx="0" qy="0" qz="0" qw="1" trigger="0" grip="0" trackpad="0" tx="0" ty="0" tracked="1"/>
   <grasp_point id="0" x="-0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="1" x="0.25" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="2" x="0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="3" x="-0.25" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="4" x="0.0" y="-0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="5" x="0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="6" x="0.0" y="0.25" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <grasp_point id="7" x="-0.25" y="0.0" z="0.0015" qx="0" qy="0" qz="0" qw="1" held="none"/>
   <cloth>
    <mesh>
     <vertices>
<v><p x="-0.25" y="-0.25" z="0.0015"/></v>
<v><p x="0.0" y="-0.25" z="0.0015"/></v>
<v><p x="0.25" y="-0.25" z="0.0015"/></v>
<v><p x="-0.25" y="0.0" z="0.0015"/></v>
<v><p x="0.0" y="0.0" z="0.0015"/></v>
<v><p x="0.25" y="0.0" z="0.0015"/></v>
<v><p x="-0.25" y="0.25" z="0.0015"/></v>
<v><p x="0.0" y="0.25" z="0.0015"/></v>
<v><p x="0.25" y="0.25" z="0.0015"/></v>
     </vertices>
    </mesh>
   </cloth>
  </frame>
 </frames>
</recording>
